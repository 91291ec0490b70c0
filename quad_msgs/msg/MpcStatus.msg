# Status of one controller step (published every control step on /quad/mpc/status).

# mode: what produced the published command
uint8 MODE_MPC = 0            # the QP solution
uint8 MODE_SHIFTED_PLAN = 1   # solver failed: previous plan, shifted
uint8 MODE_FALLBACK_LQR = 2   # solver failed repeatedly: hover LQR
uint8 MODE_NO_REFERENCE = 3   # no reference yet: hover at the current position
uint8 MODE_STALE_REFERENCE = 4  # reference too old: hold position at the last good estimate
uint8 MODE_STALE_STATE = 5    # measurement too old: level attitude, hover thrust
uint8 MODE_INVALID_INPUT = 6  # measurement rejected (non-finite / malformed): safe command

std_msgs/Header header        # stamp = stamp of the measurement this step answers

uint8 mode
string mode_text
string solver_status          # OSQP status string of this step's solve ("" if not solved)
uint32 iterations             # OSQP iterations
float64 solve_time            # wall-clock solve time [s]
float64 step_time             # wall-clock time of the whole controller step [s]
float64 cost                  # QP objective value
bool fallback                 # true if the command is not this step's QP solution
bool clipped                  # true if the command had to be clipped to the input bounds
float64[] disturbance_estimate  # estimator disturbance states (model given below)
string disturbance_model      # "input", "acceleration", "none" or "passthrough"
uint32 predicted_length       # number of predicted states in /quad/mpc/predicted_path
float64 state_age             # age of the measurement used [s]
float64 reference_age         # age of the reference used [s] (since it was received)
uint64 solver_failures_total  # failed solves since start
uint64 fallbacks_total        # steps with fallback since start
uint64 rejected_inputs_total  # rejected (malformed / non-finite) messages since start
# Time integrity (measurement/state and reference stamps, see quad_mpc.stamps): well-formed
# messages rejected for their stamp since start, per cause, before reaching the estimator.
uint64 stamp_rejections_total # all causes below
uint64 rejected_out_of_range  # negative, or an answer's stamp would not fit int32 seconds
uint64 rejected_duplicate     # stamp (reference: revision) equal to the last accepted one
uint64 rejected_out_of_order  # older than the last accepted one
uint64 rejected_stale         # older than the node's clock minus the allowed age
uint64 rejected_future        # beyond the node's clock / the last stamp by more than allowed
uint64 rejected_foreign       # from a sender this node is not paired with
uint64 messages_lost_total    # samples lost on the way: measurements missing from the Ts
                              # grid of accepted stamps, skipped reference revisions
