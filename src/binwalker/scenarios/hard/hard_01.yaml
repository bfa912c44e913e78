name: hard_01
seed: 2001
terrain: flat
time_limit_s: 300.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 6.0, y: -2.2, yaw: 0.0}
litter:
- {type: can_330ml, x: 1.262, y: -0.029, yaw: -2.119}
- {type: can_330ml, x: 4.783, y: -2.308, yaw: -1.884}
- {type: can_330ml, x: 2.954, y: 0.109, yaw: 0.782}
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
