name: csv-profile
duration_s: 1
open_loop:
  mode: voltage
  muscles:
    - {kind: csv, file: p.csv}
    - {kind: sine, offset: 2.5, amplitude: 0.5, frequency_hz: 1}
    - {kind: constant, value: 2.5}
