"""A floating parallel-jaw gripper: a palm moved by a force-limited constraint and two prismatic fingers.

There is no arm. Moving between far-apart poses teleports the gripper (SPEC section 4 allows it), but
every approach, closing, lift, descent and release is stepped through the physics engine, so grasps
hold or slip by friction and a careless place knocks things over.

Frame: the gripper origin is the tool centre point (TCP) between the finger tips. Its local +x is the
jaw axis (the fingers close along it), so a gripper yaw ``theta`` puts the jaws along (cos, sin) theta.
"""

from __future__ import annotations

import numpy as np

from pixelds.sim.bullet import pb
from pixelds.sim.physics import PhysicsConfig

FINGER_LENGTH = 0.04
FINGER_HALF = (0.003, 0.01, FINGER_LENGTH / 2)  # thickness (jaw axis), width, length
PALM_HALF = (0.014, 0.012, 0.008)  # small: the finger carriage is not a collision body
MAX_OPENING = 0.104  # distance between the inner finger faces when fully open
FINGER_SPEED = 0.25  # m/s per finger
FINGER_GAIN = 0.3
PARK = (0.0, 0.0, 1.0)  # out of the camera's way


def yaw_quaternion(theta: float) -> tuple[float, float, float, float]:
    return pb.getQuaternionFromEuler([0.0, 0.0, theta])


class Gripper:
    """The gripper body in one PyBullet client."""

    def __init__(self, client: int, physics: PhysicsConfig, grip_force: float = 8.0):
        self.client = client
        self.grip_force = grip_force
        c = client
        palm_col = pb.createCollisionShape(
            pb.GEOM_BOX,
            halfExtents=PALM_HALF,
            collisionFramePosition=[0, 0, FINGER_LENGTH + PALM_HALF[2]],
            physicsClientId=c,
        )
        palm_vis = pb.createVisualShape(
            pb.GEOM_BOX,
            halfExtents=PALM_HALF,
            visualFramePosition=[0, 0, FINGER_LENGTH + PALM_HALF[2]],
            rgbaColor=[0.3, 0.3, 0.3, 1],
            physicsClientId=c,
        )
        cols, viss = [], []
        for sign in (1, -1):
            frame = [sign * FINGER_HALF[0], 0, FINGER_HALF[2]]
            cols.append(
                pb.createCollisionShape(
                    pb.GEOM_BOX, halfExtents=FINGER_HALF, collisionFramePosition=frame, physicsClientId=c
                )
            )
            viss.append(
                pb.createVisualShape(
                    pb.GEOM_BOX,
                    halfExtents=FINGER_HALF,
                    visualFramePosition=frame,
                    rgbaColor=[0.15, 0.15, 0.15, 1],
                    physicsClientId=c,
                )
            )
        self.body = pb.createMultiBody(
            baseMass=0.3,
            baseCollisionShapeIndex=palm_col,
            baseVisualShapeIndex=palm_vis,
            basePosition=PARK,
            linkMasses=[0.03, 0.03],
            linkCollisionShapeIndices=cols,
            linkVisualShapeIndices=viss,
            linkPositions=[[0, 0, 0], [0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1]] * 2,
            linkInertialFramePositions=[[0, 0, FINGER_HALF[2]]] * 2,
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
            linkParentIndices=[0, 0],
            linkJointTypes=[pb.JOINT_PRISMATIC] * 2,
            linkJointAxis=[[1, 0, 0], [-1, 0, 0]],
            physicsClientId=c,
        )
        for link in (0, 1):
            pb.changeDynamics(
                self.body,
                link,
                lateralFriction=physics.finger_friction,
                spinningFriction=0.002,
                jointLowerLimit=0.0,
                jointUpperLimit=MAX_OPENING / 2,
                physicsClientId=c,
            )
        pb.changeDynamics(self.body, -1, lateralFriction=0.5, physicsClientId=c)
        self.constraint = pb.createConstraint(
            self.body, -1, -1, -1, pb.JOINT_FIXED, [0, 0, 0], [0, 0, 0], PARK, physicsClientId=c
        )
        self.target_pos = np.asarray(PARK, dtype=np.float64)
        self.target_yaw = 0.0
        self.set_opening(MAX_OPENING, instant=True)

    # ----------------------------------------------------------------- pose
    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        pos, orn = pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return np.asarray(pos), np.asarray(orn)

    def teleport(self, position: np.ndarray, yaw: float) -> None:
        """Jump to a pose with zero velocity, fingers keeping their opening."""
        q = yaw_quaternion(yaw)
        pb.resetBasePositionAndOrientation(self.body, list(position), q, physicsClientId=self.client)
        pb.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0], physicsClientId=self.client)
        for link in (0, 1):
            pos = pb.getJointState(self.body, link, physicsClientId=self.client)[0]
            pb.resetJointState(self.body, link, pos, 0.0, physicsClientId=self.client)
        self._hold(position, yaw)

    def park(self) -> None:
        self.teleport(np.asarray(PARK), 0.0)

    def _hold(self, position: np.ndarray, yaw: float, max_force: float = 60.0) -> None:
        self.target_pos = np.asarray(position, dtype=np.float64)
        self.target_yaw = yaw
        pb.changeConstraint(
            self.constraint,
            list(position),
            jointChildFrameOrientation=yaw_quaternion(yaw),
            maxForce=max_force,
            physicsClientId=self.client,
        )

    def move_towards(self, position: np.ndarray, speed: float = 0.4, max_force: float = 60.0):
        """Generator of constraint targets moving the TCP in a straight line at ``speed`` m/s.

        Yields after setting each sub-step target, so the caller steps the world and may stop early
        (a guarded move stops at contact).
        """
        start = self.target_pos.copy()
        goal = np.asarray(position, dtype=np.float64)
        dist = float(np.linalg.norm(goal - start))
        n = max(1, int(np.ceil(dist / (speed / 240.0))))
        for k in range(1, n + 1):
            self._hold(start + (goal - start) * (k / n), self.target_yaw, max_force)
            yield k

    # ----------------------------------------------------------------- fingers
    def set_opening(self, opening: float, instant: bool = False) -> None:
        """Command the distance between the finger faces; ``instant`` also teleports the joints."""
        q = float(np.clip(opening, 0.0, MAX_OPENING)) / 2
        if instant:
            for link in (0, 1):
                pb.resetJointState(self.body, link, q, 0.0, physicsClientId=self.client)
        for link in (0, 1):
            pb.setJointMotorControl2(
                self.body,
                link,
                pb.POSITION_CONTROL,
                targetPosition=q,
                force=self.grip_force,
                positionGain=FINGER_GAIN,
                maxVelocity=FINGER_SPEED,
                physicsClientId=self.client,
            )

    def opening(self) -> float:
        states = pb.getJointStates(self.body, [0, 1], physicsClientId=self.client)
        return float(states[0][0] + states[1][0])

    def finger_speed(self) -> float:
        states = pb.getJointStates(self.body, [0, 1], physicsClientId=self.client)
        return float(abs(states[0][1]) + abs(states[1][1]))

    def touches(self, body: int) -> tuple[bool, bool]:
        """Whether each finger touches ``body``."""
        return tuple(
            len(pb.getContactPoints(self.body, body, linkIndexA=link, physicsClientId=self.client)) > 0
            for link in (0, 1)
        )

    def touches_anything_but(self, allowed: set[int]) -> bool:
        for pt in pb.getContactPoints(bodyA=self.body, physicsClientId=self.client):
            if pt[2] not in allowed:
                return True
        return False
