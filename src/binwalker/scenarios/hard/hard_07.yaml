name: hard_07
seed: 2007
terrain: flat
time_limit_s: 300.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 6.0, y: -2.2, yaw: 0.0}
litter:
- {type: bottle_500ml, x: 3.35, y: -3.593, yaw: -1.78}
- {type: bottle_500ml_crushed, x: 4.85, y: 3.716, yaw: -1.308}
- {type: can_330ml, x: 0.254, y: -1.688, yaw: -2.507}
obstacles:
- {type: picnic_table, x: 2.5, y: 1.8, yaw: 0.0}
- {type: picnic_table, x: 2.8, y: -1.6, yaw: 0.15}
- {type: picnic_table, x: 5.8, y: 0.4, yaw: 1.5707963267948966}
- {type: bench, x: 0.8, y: 2.6, yaw: 0.0}
- {type: bench, x: 4.0, y: -3.2, yaw: 0.0}
- {type: bench, x: 4.2, y: 3.3, yaw: 0.0}
- {type: bench, x: 1.0, y: -1.9, yaw: 0.3}
area:
- [-0.8, -4.0]
- [6.8, -4.0]
- [6.8, 4.1]
- [-0.8, 4.1]
