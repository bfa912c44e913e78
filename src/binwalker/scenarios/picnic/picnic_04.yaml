name: picnic_04
seed: 1004
terrain: flat
time_limit_s: 300.0
robot: {x: 0.0, y: 0.0, yaw: 0.0}
station: {x: 6.0, y: -2.2, yaw: 0.0}
litter:
- {type: bottle_500ml, x: 0.804, y: -1.949, yaw: -2.272}
- {type: bottle_500ml, x: 4.651, y: -1.973, yaw: 0.38}
- {type: bottle_500ml, x: 0.986, y: -0.142, yaw: -1.102}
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
