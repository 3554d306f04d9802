"""Column layout of the flat per-variant arrays the kernels read and write.

The Python side (``ensemble.engine.driver``) packs and unpacks by these names; the kernels read
them as compile-time constants.
"""

# par: float64 (V, N_PAR)
P_OMEGA, P_DT, P_STOP, P_EPS_N, P_EPS_T, P_C_RUB, P_MU = range(7)
P_K_B, P_C_B, P_K_B1, P_C_B1, P_K_B2, P_DELTA_1, P_BETA_S = range(7, 14)
P_SURF, P_NEWTON_TOL, P_DIV_LIMIT, P_AUG_TOL = range(14, 18)
N_PAR = 18

# ipar: int32 (V, N_IPAR)
I_RUB, I_LAW, I_N_IDX, I_T_IDX, I_N_SIGN, I_STEPS, I_REC, I_DECIM = range(8)
I_ACTIVE, I_MAX_IT, I_AUG, I_ACC, I_SWITCH, I_OP = range(8, 14)
N_IPAR = 14  # I_OP: the row of the shared step operators P1, P2, H (one per speed and step)

# I_SWITCH: how a step treats the switches of the fault laws (IntegrationSettings.switching)
SWITCH_ENDPOINT, SWITCH_LOCATED = 0, 1

# hist: float64 (V, N_HIST), carried from step to step
H_F_T, H_LAM, H_STATE, H_LIFTED, H_F_N = range(5)
N_HIST = 5

# stats: float64 (V, N_STATS); counted over the recorded window (ACC = 1) except the
# Newton and divergence flags, which count always
S_STEPS, S_CONTACT, S_STICK, S_IMPACTS, S_F_N_MAX, S_LIFT, S_BASE_CONTACTS = range(7)
S_NEWTON_FAIL, S_NEWTON_MAX_IT, S_DIVERGED, S_NEWTON_ITERS, S_ALL_STEPS = range(7, 12)
# running minimum and maximum of the output DOFs (Q_OUT order) over the recorded window
S_MIN = 12  # S_MIN + c, c in 0..4 (order of Q_OUT)
S_MAX = 17
N_STATS = 22

# rec: float64 (R, samples_per_rev, N_REC), one revolution of history for recorded variants
R_RUB_Y, R_RUB_Z, R_BRG_Y, R_BRG_Z, R_YP, R_F_N, R_F_T, R_STATE = range(8)
N_REC = 8

# Contact states, coded as in the source (ensemble.faults.rub)
NO_CONTACT, SLIDING, STICKING = 1, 2, 3

# Pedestal laws (ensemble.faults.pedestal)
HEALTHY, EXACT, SIMPLIFIED = 0, 1, 2

# Located rub: |F_T| within this relative distance of mu F_N counts as on the limit
AT_LIMIT = 1e-9

# Newton: smallest fraction of a step tried by the backtracking before a new full step
BACKTRACK_MIN = 1e-3

# Reduced coordinates: q[0:2] the rub node (y, z), q[2] the pedestal y_p, q[3:5] the node
# whose bearing sits on the pedestal (y, z); names per rotor: ensemble.model.channels.
Q_RUB_Y, Q_RUB_Z, Q_PED, Q_BRG_Y, Q_BRG_Z = range(5)
N_NL = 3  # nonlinear DOFs are q[0:3]
Q_OUT = (Q_RUB_Y, Q_RUB_Z, Q_BRG_Y, Q_BRG_Z, Q_PED)  # output DOFs: rub, bearing, pedestal
