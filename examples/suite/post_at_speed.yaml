# A pedestrian-sized post (0.3 m) on the reference path, the ego at 6 m/s with a 10 m LiDAR:
# it must see the post in time and pass it or stop for it (never outdrive the sensor).
version: 1
name: post-at-speed
environment: unstructured
bounds: [0, 0, 60, 20]
duration_s: 40
ego:
  pose: {x: 1.0, y: 10.0, yaw_deg: 0}
  speed: 6.0
  desired_speed: 6.0
  path: [[1, 10], [55, 10]]
static_obstacles:
  - {type: box, x: 30.0, y: 10.0, length: 0.3, width: 0.3, yaw_deg: 0}
