# A physical model of the paper's electrodynamic shake table (Enokida, Ikago & Kajiwara 2022, Section 4):
#   ./scripts/shake-table simulate --mode nde --table-model examples/tables/paper_electrodynamic.yaml
# Every field, its unit and its allowed range: docs/fidelity.md; each effect is switched off by enabled: false.
# The inner loop (suspension, actuator gain, delay) is fitted so that the identification of this whole model at
# 15 mm is the paper's, Eq. 16 (bench/fit_table_model.py --identified); the accelerometer's sensitivity and
# noise floor are fitted to the IBC cells of Table 2 at 80 % (bench/fit_table_sensors.py); the other effects' values are first
# estimates in the ranges docs/fidelity.md cites, not fitted. What they predict, and what not: docs/fidelity.md.
# A field left out keeps its default (table_plant/physical.py).
format: shake-table-table-model/1
name: paper electrodynamic table (inner loop fitted to Eq. 16, accelerometer to Table 2 at 80 % IBC)
mass: 200.0                   # moving mass: table, rigs and coil [kg] (the paper's m0)
suspension_stiffness: 707.43    # [N/m]    fitted (bench/fit_table_model.py --identified)
suspension_damping: 4814.65     # [N s/m]  fitted
delay: 0.0                    # [s] the table loop's pure delay, fitted: the loop and the converter's 1 ms make
                              #     Eq. 16's 4 ms (0 and 1 ms tried; 1 ms identifies 0.094 from Eq. 16, 0 ms 0.047)
substeps: 10                  # sub-steps per 1 ms step
seed: 1                       # seed of the sensors' noise
actuator:
  enabled: true
  mode: current               # the amplifier's current loop drives the coil
  force_constant: 60.0        # Kf [N/A]
  resistance: 1.0             # R [ohm]
  inductance: 0.005           # L [H]
  amplifier_gain: 239.4519    # [A per unit of the inner controller's output]: Kf * gain = the fitted ga (14367 N)
  current_loop_gain: 45.0     # [V/A]
  voltage_limit: 150.0        # [V]
  current_limit: 100.0        # [A]
friction:
  enabled: true
  coulomb: 10.0               # Fc [N]
  static: 15.0                # Fs [N]
  stribeck_velocity: 0.01     # vs [m/s]
  viscous: 0.0                # b [N s/m]
  regularisation: 0.001       # v_reg [m/s]
accelerometer:
  enabled: true
  bandwidth_hz: 300.0         # servo accelerometer's band
  damping: 0.7
  noise_rms: 0.00061          # [m/s^2] at 1 kHz sampling; fitted (bench/fit_table_sensors.py): next to
                              #     nothing, the converter's quantisation is the floor
  sensitivity: 0.9715         # measured per true acceleration; fitted (bench/fit_table_sensors.py)
  hum_rms: 0.0                # mains pickup [m/s^2]
  hum_hz: 60.0                # [Hz] (Osaka: 60 Hz)
displacement_sensor:
  enabled: true
  cycle: 0.001                # magnetostrictive transducer's measurement cycle [s]
  resolution: 1.0e-6          # [m]
  noise_rms: 2.0e-6           # [m]
converter:
  enabled: true
  latency_steps: 1
  acceleration_resolution: 0.0006103515625   # 16 bit over +-20 m/s^2
  displacement_resolution: 9.1552734375e-06  # 16 bit over +-0.3 m
vibration:
  enabled: true
  frequency_hz: 80.0
  damping: 0.02
  participation: 0.05
