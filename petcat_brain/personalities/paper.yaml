# The paper's brain, exactly: no mode persistence, 8 s minimum dwell, temperature 0.8,
# decisions every U(1.5, 4.0) s, a mood drifting with a 60 s time constant around 0.
name: paper
description: the paper's parameters, exactly (the default)
mode_persistence: 0.0
min_dwell_s: 8.0
temperature: 0.8
decision_period_s: [1.5, 4.0]
mood: {time_constant: 60.0, stationary_std: 0.4, mean: 0.0}
