# One bottle already inside the grasp workspace (0.72 m ahead): the grasp chain runs without
# walking. The station is far away, so without a walking policy the unloading cannot run.
name: reach_bottle
seed: 7
terrain: flat
time_limit_s: 60.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 4.0, y: -2.0, yaw: 0.0}
litter:
- {type: bottle_500ml, x: 0.72, y: 0.02, yaw: 0.4}
obstacles: []
area: [[-0.8, -2.8], [4.8, -2.8], [4.8, 0.8], [-0.8, 0.8]]
