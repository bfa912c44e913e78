name: hard_06
seed: 2006
terrain: flat
time_limit_s: 300.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 6.0, y: -2.2, yaw: 0.0}
litter:
- {type: can_330ml, x: 3.967, y: 0.343, yaw: 2.651}
- {type: can_330ml, x: 2.478, y: 0.229, yaw: 2.487}
- {type: can_330ml, x: 0.808, y: -1.193, yaw: -0.623}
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
