name: hard_04
seed: 2004
terrain: rough
time_limit_s: 300.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 6.0, y: -2.2, yaw: 0.0}
litter:
- {type: bottle_500ml_crushed, x: 4.65, y: -3.568, yaw: 2.616}
- {type: can_330ml, x: 3.849, y: 0.145, yaw: -2.81}
- {type: bottle_500ml, x: 2.417, y: 0.035, yaw: 3.078}
obstacles:
- {type: picnic_table, x: 2.5, y: 1.8, yaw: 0.0}
- {type: picnic_table, x: 2.8, y: -1.6, yaw: 0.15}
- {type: picnic_table, x: 5.8, y: 0.4, yaw: 1.5707963267948966}
- {type: bench, x: 0.8, y: 2.6, yaw: 0.0}
- {type: bench, x: 4.0, y: -3.2, yaw: 0.0}
area:
- [-0.8, -4.0]
- [6.8, -4.0]
- [6.8, 3.4]
- [-0.8, 3.4]
