# The ego stands right behind a wide obstacle, too close to steer round it forwards, with a
# second one staggered behind it: it must back up once, then pass both.
version: 1
name: back-up
environment: unstructured
bounds: [0, 0, 30, 20]
duration_s: 60
ego:
  pose: {x: 5.0, y: 10.0, yaw_deg: 0}
  desired_speed: 2.0
  path: [[5, 10], [26, 10]]
static_obstacles:
  - {type: box, x: 8.6, y: 10.2, length: 1.2, width: 3.0, yaw_deg: 0}
  - {type: box, x: 15.0, y: 8.8, length: 1.6, width: 1.6, yaw_deg: 0}
