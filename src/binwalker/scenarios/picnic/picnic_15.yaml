name: picnic_15
seed: 1015
terrain: flat
time_limit_s: 300.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 6.0, y: -2.2, yaw: 0.0}
litter:
- {type: bottle_500ml, x: 0.94, y: -1.867, yaw: -0.933}
- {type: bottle_500ml, x: 3.957, y: 0.39, yaw: -2.236}
- {type: bottle_500ml, x: 4.873, y: 2.347, yaw: 2.999}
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
