# A settled adult house cat: a mode holds for minutes once it has held a while, decisions
# come slower, and the mood drifts over minutes, leaning to low energy and sociability.
# Mood dimensions: energy, alertness, sociability, curiosity, comfort, play.
name: house_cat
description: a settled adult house cat; long stays in a mode, low energy
mode_persistence: 1.5
min_dwell_s: 20.0
temperature: 0.8
decision_period_s: [3.0, 8.0]
mood: {time_constant: 300.0, stationary_std: 0.35, mean: [-0.4, -0.1, 0.2, -0.2, 0.4, -0.2]}
# People (/petcat/touch, /petcat/person): petting calms it and makes it sociable, and a
# sociable house cat walks over to a person instead of a vantage spot or a waypoint, and
# rests or grooms beside them instead of on its bed.
touch_response: 1.0
approach_person: true
# Naps where a cat naps: RESTING begun away from the bed, the couch or the sunny patch walks
# there first (slowly: walk runs at 0.3 of its speed in RESTING), then rests.
walk_to_rest: true
