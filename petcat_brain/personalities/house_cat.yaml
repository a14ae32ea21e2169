# A settled adult house cat: a mode holds for minutes once it has held a while, decisions
# come slower, and the mood drifts over minutes: low energy, watchful and sociable.
# Mood dimensions: energy, alertness, sociability, curiosity, comfort, play.
name: house_cat
description: a settled adult house cat; long stays in a mode, low energy
mode_persistence: 1.5
min_dwell_s: 30.0
temperature: 0.7
decision_period_s: [3.0, 8.0]
mood: {time_constant: 300.0, stationary_std: 0.25, mean: [-1.0, 0.45, 0.3, -0.2, 0.4, -0.2]}
# People (/petcat/touch, /petcat/person): petting calms it and makes it sociable, and a
# sociable house cat walks over to a person instead of a waypoint, and rests or grooms
# beside them instead of on its bed.
touch_response: 1.0
approach_person: true
# Naps where a cat naps: a nap (below) begun away from the bed, the couch or the sunny
# patch walks there first (slowly: walk runs at 0.3 m/s in RESTING), then lies down.
walk_to_rest: true
# It keeps to the nearest spot (one a metre farther is chosen e^-2 as often), and it watches
# from where it is: walking to the sunny patch or the couch whenever it grew watchful was a
# third of its walking, and the spots are 4 m apart in the corners of the room.
spot_choice_m: 0.5
watch_in_place: true
# Cat postures in place of the paper's skills: resting without being tired it loafs
# sitting (a low loaf crouch was a few seconds' lying between sits), it watches sitting or
# crouched low (a watching stay is a crouch: sitting to watch whatever the brain chose made
# it sit 5 points more and stand 4 less than pet cats), and in GROOMING it sits and licks
# its paws. It lies down only to nap: a lie_belly the policy picks while awake becomes a sit
# or a crouch (a few seconds' lying between two sits is not a cat's).
postures:
  RESTING: {stay: sit, lie_belly: sit, crouch: sit}
  OBSERVING: {stay: crouch, walk: sit, lie_belly: sit}
  GROOMING: {stay: groom, crouch: groom, lie_belly: sit}
  STALKING: {lie_belly: crouch}
  EXPLORING: {lie_belly: sit}
  PLAYING: {lie_belly: crouch}
# Drives: being awake tires it (walking twice as fast) and lying rests it. At fatigue 0.9,
# about 13 minutes awake, it falls asleep whatever it is doing (a meal under way first),
# and it sleeps until fully rested: a nap of about 7 minutes every 20, three an hour. The
# cycle is regular so that an hour holds three whole naps wherever it starts (naps begun
# whenever RESTING was drawn after a lower nap_fatigue put three or four into an hour,
# and lying with them swung by 8-10 points). Hungry about every 25 minutes: a 100 s meal
# at the bowl, then a 75 s wash (a hungry cat does not wake to eat: it eats when it wakes).
drives: {fatigue_awake_s: 895.0, fatigue_rest_s: 440.0, fatigue_mood: 0.2, nap_fatigue: 0.9,
         sleep_fatigue: 0.9, wake_fatigue: 0.0, hungry_after_s: 1500.0, meal_s: 100.0,
         groom_after_meal_s: 75.0, hunger_mood: 0.1}
