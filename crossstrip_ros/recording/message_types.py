"""The Python class of a ROS 2 type name ('pkg/msg/Type'), as rosidl generates it."""

import importlib


def message_class(type_name):
    """Return the message class of ``type_name`` (an action's feedback topic's type too)."""
    package, kind, name = type_name.split('/')
    module = importlib.import_module(f'{package}.{kind}')
    if kind == 'action' and name.endswith('_FeedbackMessage'):
        # What rosidl generates for the feedback topic: MoveTip.Impl.FeedbackMessage.
        return getattr(module, name[:-len('_FeedbackMessage')]).Impl.FeedbackMessage
    return getattr(module, name)
