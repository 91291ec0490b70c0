"""State and input layout of the 12-state quadcopter model (the paper's order).

Frames: world NED (x north, y east, z down, metres), body FRD, ZYX Euler angles (rad).

State ``x`` (shape (12,)):
    0 x, 1 y, 2 z            position in world NED [m]
    3 vx, 4 vy, 5 vz         velocity in world NED [m/s]
    6 phi, 7 theta, 8 psi    roll, pitch, yaw (ZYX Euler) [rad]
    9 p, 10 q, 11 r          body rates about body FRD axes [rad/s]

Input ``u`` (shape (4,)) per the paper's eqs. 1-4:
    0 u1 total thrust [N], 1 u2 roll thrust difference [N], 2 u3 pitch thrust difference [N],
    3 u4 yaw moment [N m].
"""

NX = 12
NU = 4

X, Y, Z, VX, VY, VZ, PHI, THETA, PSI, P, Q, R = range(NX)
U1, U2, U3, U4 = range(NU)

POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
EULER = slice(6, 9)
RATES = slice(9, 12)

STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "phi", "theta", "psi", "p", "q", "r")
INPUT_NAMES = ("u1", "u2", "u3", "u4")
