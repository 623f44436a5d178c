# Semistructured: the known road boundary juts into the ego's lane across the reference path
# (a kerb, a bus stop): only the map tells. The ego must pass it in the other lane.
version: 1
name: kerb-in-lane
environment: semistructured
bounds: [0, 0, 32, 20]
duration_s: 40
ego:
  pose: {x: 1.0, y: 9.0, yaw_deg: 0}
  desired_speed: 2.0
  path: [[1, 9], [28, 9]]
road:
  lane_width: 2.0
  boundaries: [[[0, 8], [13, 8], [13, 9.6], [15, 9.6], [15, 8], [32, 8]], [[0, 12], [32, 12]]]
