name: picnic_06
seed: 1006
terrain: flat
time_limit_s: 300.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 6.0, y: -2.2, yaw: 0.0}
litter:
- {type: bottle_500ml, x: 1.182, y: -0.275, yaw: 1.853}
- {type: bottle_500ml, x: 2.13, y: -0.036, yaw: -1.687}
- {type: bottle_500ml, x: 1.007, y: -1.725, yaw: 3.099}
obstacles:
- {type: picnic_table, x: 2.5, y: 1.8, yaw: 0.0}
- {type: picnic_table, x: 2.8, y: -1.6, yaw: 0.15}
- {type: picnic_table, x: 5.8, y: 0.4, yaw: 1.5707963267948966}
- {type: bench, x: 0.8, y: 2.6, yaw: 0.0}
area:
- [-0.8, -3.0]
- [6.8, -3.0]
- [6.8, 3.4]
- [-0.8, 3.4]
