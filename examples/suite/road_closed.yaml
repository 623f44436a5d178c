# Semistructured: a known road boundary closes the road across the reference path (no LiDAR
# return tells: returns on known boundaries are the road). The ego must stop before it.
version: 1
name: road-closed
environment: semistructured
bounds: [0, 0, 30, 20]
duration_s: 30
ego:
  pose: {x: 1.0, y: 9.0, yaw_deg: 0}
  desired_speed: 2.0
  path: [[1, 9], [26, 9]]
road:
  lane_width: 2.0
  boundaries: [[[0, 8], [30, 8]], [[0, 12], [30, 12]], [[15, 8], [15, 12]]]
