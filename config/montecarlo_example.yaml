# Monte Carlo drops (parachute-sim montecarlo config/montecarlo_example.yaml): a drop from 300 m with
# the load, the release deflection, the canopy's porosity and the wind scattered, and a gust.
cases: 1000                 # --cases wins
seed: 1                     # --seed wins
duration: 120.0             # s; a case ends at touchdown
output_dt: 0.1              # s, a multiple of the 0.02 s integration step
parameters:
  altitude: 300.0
  load_mass: {normal: {mean: 100, std: 10}}
  gamma0: {uniform: {low: 0.0, high: 0.4}}
  porosity: {choice: [0.042, 0.096]}
  wind_speed: {truncnormal: {mean: 5, std: 2, low: 0}}
  wind_direction: {uniform: {low: 0, high: 360}}   # degrees clockwise from north, blowing toward
  turbulence: moderate
  line_length: 9.1
events:
  - wind_gust: {t: {uniform: {low: 5, high: 30}}, amplitude: {normal: {mean: 3, std: 1}},
                duration: 4.0, direction: horizontal}
