"""A point-to-point motion profile: trapezoidal velocity, integrated in fixed small steps."""

import math


class ProfileMotion:
    """
    One axis moving toward a target under velocity, acceleration and deceleration limits.

    Each step heads for the largest velocity from which the target can still be reached with
    the deceleration limit, changing velocity by at most the acceleration per second when
    speeding up. From rest this is the trapezoidal (or triangular) profile, to within a step;
    a new target mid-move blends from the current velocity.
    """

    def __init__(self, position=0.0):
        self.position = float(position)
        self.velocity = 0.0

    def step(self, dt, target, max_velocity, acceleration, deceleration):
        """Advance by dt seconds toward target; return True once at rest on the target."""
        error = target - self.position
        direction = 1.0 if error >= 0.0 else -1.0
        distance, speed = abs(error), self.velocity * direction   # along the way to go
        if distance <= 1e-6 and abs(speed) <= deceleration * dt:
            self.position, self.velocity = float(target), 0.0
            return True
        if speed < 0.0:
            # Moving away from the target: slow down first.
            new_speed = min(speed + deceleration * dt, 0.0)
        else:
            # The speed after this step from which braking at `deceleration` ends exactly on
            # the target, counting the step's own travel (v'^2 = 2 d (e - (v + v') dt / 2)).
            braking = deceleration * dt
            root = braking * braking - 4.0 * (braking * speed - 2.0 * deceleration * distance)
            brake_speed = 0.5 * (-braking + math.sqrt(max(root, 0.0)))
            if brake_speed <= braking and speed <= 2.0 * braking:
                # The last step of the braking ramp: arrive and stop.
                self.position, self.velocity = float(target), 0.0
                return True
            wanted = min(max_velocity, brake_speed)
            if wanted > speed:
                new_speed = min(wanted, speed + acceleration * dt)
            elif wanted == brake_speed:
                new_speed = wanted          # on the braking curve
            else:
                new_speed = max(wanted, speed - deceleration * dt)
        self.position += direction * 0.5 * (speed + new_speed) * dt
        self.velocity = direction * new_speed
        return False

    def brake(self, dt, deceleration):
        """Slow down toward rest with the given deceleration; return True once at rest."""
        change = deceleration * dt
        if abs(self.velocity) <= change:
            self.position += 0.5 * self.velocity * dt
            self.velocity = 0.0
            return True
        velocity = self.velocity - math.copysign(change, self.velocity)
        self.position += 0.5 * (self.velocity + velocity) * dt
        self.velocity = velocity
        return False

    def stop(self):
        """Stop at once (power removed)."""
        self.velocity = 0.0


def trapezoid_time(distance, max_velocity, acceleration, deceleration):
    """Return the duration of a rest-to-rest move of ``distance`` under these limits."""
    distance = abs(distance)
    if distance == 0.0:
        return 0.0
    # Distance needed to reach max_velocity and stop again.
    ramps = max_velocity ** 2 / (2.0 * acceleration) + max_velocity ** 2 / (2.0 * deceleration)
    if distance >= ramps:
        return (max_velocity / acceleration + max_velocity / deceleration
                + (distance - ramps) / max_velocity)
    peak = math.sqrt(2.0 * distance * acceleration * deceleration / (acceleration + deceleration))
    return peak / acceleration + peak / deceleration
