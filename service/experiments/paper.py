"""The paper's reference figures (Chang & Padir, on the hardware), beside which the experiments
print theirs: one module, so that every table, JSON file and the report quote the same numbers."""

#: The plug task over 20 trials (paper IV, Table II): success rate and completion times.
PLUG_TASK = {
    "trials": 20,
    "success_rate": 1.0,
    "completion_min_s": 29.38,
    "completion_max_s": 33.97,
    "completion_mean_s": 31.53,
}

#: Experiment 1 (paper Table I), power cable: the model's coefficients (a0, a1, a2, b0, b1, b2)
#: of x = a0 + a1 y + a2 y², z = b0 + b1 y + b2 y² at the grasp, per initial state.
TABLE_I = {
    "left": (-1.882, -7.295, -5.773, -6.041, -20.004, -15.528),
    "middle": (-0.385, -2.670, -2.191, -1.917, -6.981, -5.243),
    "right": (0.006, -1.377, -1.125, -0.979, -3.955, -2.806),
}

#: Experiment 2: the mean time of the pose alignment per cable [s].
ALIGN_MEAN_S = {"power": 5.59, "hdmi": 12.26}
