"""Test-session set-up: keep DDS on loopback and on a domain of this session's own."""

import os
import random

# Before anything imports rclpy: Fast DDS must never discover beyond loopback, and parallel
# test runs on one machine must not see each other's nodes.
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 100))
