# ViSurf haptic rig split over two CAN buses for a faster cycle (800 Hz).
# The linear axes sit on can0; the rotary axes and the force/torque sensor on can1.
# The master sends SYNC on both buses from the same clock thread.
#
# Bus load at 800 Hz (nominal frame lengths):
#   can0: SYNC 47 + 3 RPDO x 95 + 3 TPDO x 95               =  617 bit/cycle = 49.4 %
#   can1: SYNC 47 + 3 RPDO x 95 + 3 TPDO x 95 + 2 x 95      =  807 bit/cycle = 64.6 %
# (+ heartbeats, 0.2 % per bus.) The single-bus rig (configs/rig.yaml) tops out at 500 Hz.
rig:
  backend: sim              # sim: in-process simulated rig on the bus; canopen: real hardware
  cycle_hz: 800             # SYNC and control cycle, both buses
  mode: csv                 # csv (target_velocity) or csp (target_position)
  force_mode: false         # true: use the mode even if a drive's 0x6502 does not list it (warns)
  bus_load_ceiling: 0.70    # refuse a PDO configuration above this fraction of the bit rate
  bit_stuffing: none        # none (nominal frame length) or worst_case
  boot_timeout_s: 2.0       # boot-up / NMT state waits (a node's own boot_timeout_s wins)
  sdo_timeout_s: 0.3        # SDO response timeout (per node: sdo_timeout_s)
  sdo_retries: 1            # SDO retransmissions after a timeout (per node: sdo_retries)
  state_timeout_s: 0.5      # CiA 402 transition timeout
  mode_timeout_s: 0.5       # wait for 0x6061 to show the mode written to 0x6060
  heartbeat_producer_ms: 100  # written to every node's 0x1017
  heartbeat_consumer_ms: 350  # a node silent this long is lost
  master_node_id: 127       # the master's own heartbeat is 0x700 + this id ...
  master_heartbeat_ms: 100  # ... every this many ms, sent by the cycle itself (0: none)
  pdo_miss_limit: 50        # consecutive cycles without a node's TPDO -> fault
  foreign_sync: warn        # SYNC frames another producer sent: warn, or quick_stop
  realtime_priority: auto   # SCHED_FIFO for the device's process: auto (when it runs alone;
                            # one line when not permitted), on (refuse without it), off

buses:
  can0:
    interface: virtual      # python-can interface: virtual, socketcan (vcan0 / can0), pcan, ...
    channel: visurf-can0
    bitrate: 1000000
  can1:
    interface: virtual
    channel: visurf-can1
    bitrate: 1000000

defaults:
  drive:
    eds: eds/drive.eds
    rpdo:
      - [controlword, target_velocity]          # 6 bytes, taken at the next SYNC
    tpdo:
      - [statusword, position_actual_value]     # 6 bytes, sent on every SYNC
    # Any PDO number the device has (1..512), a COB-ID of your own, or the
    # device's pre-mapped PDOs as they are:
    #   rpdo: [{number: 4, objects: [controlword, target_velocity], cob_id: 0x501}]
    #   use_existing_mapping: true   # then: rpdo: [4] (the EDS's RPDO4 mapping)
    dead_master:                  # how the drive notices a hung or killed master
      consumer_ms: 350            # 0x1016: watch the master's heartbeat (rig.master_*)
      abort_connection: quick_stop  # 0x6007: none, fault, disable_voltage or quick_stop
      communication_error: pre_operational  # 0x1029:01: pre_operational, no_change, stopped
    quick_stop_option: 2          # 0x605A: 2 = quick stop ramp, then SWITCH ON DISABLED
    sdo:                          # written in order after the PDO mapping, before enabling;
                                  # checked against the EDS (exists, writable, type, range)
      - {index: 0x6085, subindex: 0, value: 10000000}  # quick stop deceleration, counts/s^2
      - {index: 0x605E, subindex: 0, value: 2}         # fault reaction: quick stop ramp
    emcy_reaction:                # by EMCY code: quick_stop (the default) or warn
      default: quick_stop
      0x4000-0x4FFF: warn         # temperature warnings: logged and on /device/status
    # mandatory: true             # only aux nodes may be optional (mandatory: false)
    # boot_timeout_s: 2.0         # per node: its own boot, SDO timeout and retries
    # identity: {vendor_id: 0x00000F5F, product_code: 1, serial_number: 4711}  # 0x1018
  ft_sensor:
    eds: eds/ft_sensor.eds
    tpdo:
      - [force_x, force_y, force_z]             # 3 x INTEGER16
      - [torque_x, torque_y, torque_z]
    wrench:                       # which object is which axis: value x scale = unit
      force_x: {object: force_x, scale: 0.01, unit: N}   # 0x6130:01, +-327 N range
      force_y: {object: force_y, scale: 0.01, unit: N}
      force_z: {object: force_z, scale: 0.01, unit: N}
      torque_x: {object: torque_x, scale: 0.0005, unit: Nm}  # 0x6131:01, +-16 N.m range
      torque_y: {object: torque_y, scale: 0.0005, unit: Nm}
      torque_z: {object: torque_z, scale: 0.0005, unit: Nm}
    emcy_reaction:
      0x4000-0x4FFF: warn

nodes:
  axis_x:
    role: drive
    bus: can0
    node_id: 1
    joint: &linear
      kind: linear
      axis: x
      direction: 1
      position_counts_per_unit: 10000000       # counts per metre (0.1 um)
      velocity_counts_per_unit_per_s: 1000000  # counts per m/s
      position_min: -0.15                      # m
      position_max: 0.15
      velocity_max: 0.5                        # m/s
      accel_max: 10.0                          # m/s^2
  axis_y:
    role: drive
    bus: can0
    node_id: 2
    joint: {<<: *linear, axis: y}
  axis_z:
    role: drive
    bus: can0
    node_id: 3
    joint: {<<: *linear, axis: z, direction: -1}
  axis_rx:
    role: drive
    bus: can1
    node_id: 4
    joint: &rotary
      kind: rotary
      axis: x
      direction: 1
      position_counts_per_unit: 1000000        # counts per radian
      velocity_counts_per_unit_per_s: 1000000  # counts per rad/s
      position_min: -1.0                       # rad
      position_max: 1.0
      velocity_max: 3.0                        # rad/s
      accel_max: 60.0                          # rad/s^2
  axis_ry:
    role: drive
    bus: can1
    node_id: 5
    joint: {<<: *rotary, axis: y}
  axis_rz:
    role: drive
    bus: can1
    node_id: 6
    joint: {<<: *rotary, axis: z}
  ft_sensor:
    role: ft_sensor
    bus: can1
    node_id: 7
    frame: tool                                # the sensor rotates with the handle

sim:
  seed: 1
  handle_mass_kg: 0.8
  handle_inertia_kg_m2: 0.002
  velocity_loop_gain_per_s: 150.0
  force_noise_n: 0.02
  torque_noise_nm: 0.0005

# The haptic loop (visurf/drivers/haptics), run inside the cycle above. A launch
# file's [device] section may override single keys (device.haptics).
haptics:
  admittance:                   # M dv/dt + D v = F_hand + F_contact
    mass_kg: 1.0                # virtual mass of the handle (linear axes)
    damping_n_s_per_m: 40.0     # free-air speed = force / damping (2 N -> 50 mm/s)
    inertia_kg_m2: 0.01         # virtual inertia (rotary axes)
    damping_nm_s_per_rad: 0.5
    deadband_n: 0.1             # hand forces below this are sensor offset / noise
    deadband_nm: 0.005
    tracking_gain_per_s: 30.0   # follow the mass-damper's position too (0: off); makes up
                                # for the drives' velocity loop giving way under the hand
    tracking_error_max_m: 0.005
  contact:                      # defaults; a contact carries its tool's stiffness and
    stiffness_n_per_m: 2000.0   # its form's hardness (/<tool>/stiffness_n_per_m,
    hardness_n: 8.0             # /forms/<id>/hardness_n) when they are set
    max_age_s: 0.1              # an older contact proxy is stale: its force fades out
    fade_s: 0.1                 # over this long, linearly (and back in when fresh again)
  safety:
    force_max_n: 20.0           # clamp of the rendered contact force
    ramp_s: 0.2                 # rendered forces ramp in over this after enabling
    velocity_max_m_per_s: 0.3   # below the joints' velocity_max
    angular_velocity_max_rad_per_s: 2.0
    workspace_min_m: [-0.14, -0.14, -0.14]   # inside the joints' position limits
    workspace_max_m: [0.14, 0.14, 0.14]
    overrun_limit: 20           # this many cycles in a row after skipped ones -> quick stop
    wrench_max_n: 300.0         # inside the sensor's +-327 N range
    stuck_cycles: 100           # identical wrench readings in a row -> stuck sensor
