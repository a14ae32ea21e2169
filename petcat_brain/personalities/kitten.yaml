# A kitten: quick to change its mind, energetic and playful, mood swinging within a minute.
# Mood dimensions: energy, alertness, sociability, curiosity, comfort, play.
name: kitten
description: energetic and playful; short modes, quick decisions
mode_persistence: 0.0
min_dwell_s: 6.0
temperature: 0.8
decision_period_s: [1.0, 3.0]
mood: {time_constant: 40.0, stationary_std: 0.45, mean: [0.5, 0.3, 0.2, 0.4, -0.2, 0.5]}
# People: a touch moves a kitten less (it is soon off again), but it follows people around.
touch_response: 0.6
approach_person: true
