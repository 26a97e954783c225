# Every parameter of parachute_sim: its default, unit, allowed values and meaning.
#
# This is the one place where defaults and ranges are defined. The physics core and the command line
# read it directly; the ROS node declares each parameter from it (descriptor, range, read_only);
# config/parachute_sim.yaml is the matching ROS parameters file, written by tools/write_ros_params.py
# (test/test_packaging.py::test_ros_parameters_file_matches_the_spec checks that the two agree).
#
# Keys of an entry: default, unit, description, either min/max (numbers, inclusive) or choices (a
# list, or `registry`: the names of the model registry), and
# optionally read_only. Entries under `physics:` define the model
# (parachute_sim.physics.parameters.Parameters).

physics:
  load_mass:
    default: 100.0
    unit: kg
    min: 1.0
    max: 5000.0
    description: "Mass of the suspended load m_l (the report's W_l = 100 kp is m_l = 100 kg)."
  apparent_mass:
    default: 100.0
    unit: kg
    min: 0.1
    max: 10000.0
    description: >-
      Apparent (added) air mass of the canopy m_c at sea-level density rho0 = 1.225 kg/m^3; scaled with
      rho/rho0 at other densities (constant apparent volume). mu_c = m_c / m_l.
  line_length:
    default: 9.1
    unit: m
    min: 0.5
    max: 100.0
    description: "Distance s from the load point L to the canopy centre C along the suspension lines."
  canopy_radius:
    default: 3.0
    unit: m
    min: 0.1
    max: 50.0
    description: "Radius R of the inflated canopy; reference area S = pi R^2, reference length 2R."
  inertia_radius_sq:
    default: 0.344
    unit: m^2
    min: 0.0
    max: 100.0
    description: "Square of the canopy's radius of inertia i_c^2 about its centre C (I_c = m_c i_c^2)."
  porosity:
    default: 0.096
    unit: "1"
    min: 0.0
    max: 1.0
    description: >-
      Effective porosity eta of the canopy cloth. Selects a shipped coefficient table (0, 0.042 or
      0.096); with coefficients_file set it only labels the user's table.
  atmosphere:
    default: constant
    unit: ""
    choices: [constant, isa]
    description: >-
      'constant': density air_density throughout; 'isa': ICAO standard atmosphere density at the
      load's current altitude (starting at altitude).
  air_density:
    default: 1.225
    unit: kg/m^3
    min: 0.001
    max: 5.0
    description: "Air density rho used when atmosphere is 'constant'."
  altitude:
    default: 1000.0
    unit: m
    min: 0.0
    max: 20000.0
    description: >-
      Initial altitude of the load above the ground (the ground is at sea level). The load's altitude
      is altitude - x'; ground contact when it reaches 0. With atmosphere 'isa' it sets the density.
  gravity:
    default: 9.81
    unit: m/s^2
    min: 0.1
    max: 100.0
    description: "Acceleration due to gravity g."
  gamma0:
    default: 0.25
    unit: rad
    min: -1.5
    max: 1.5
    description: >-
      Initial deflection gamma0 of the parachute axis from the vertical, applied as a gamma kick to
      the steady descent (the report's 0.25 rad = 14.3 deg).
  omega0:
    default: 0.0
    unit: rad/s
    min: -10.0
    max: 10.0
    description: "Initial angular velocity omega of the parachute axis."
  coefficients_file:
    default: ""
    unit: ""
    description: >-
      Path of a user coefficient table (CSV, see config/coefficients/README.md). Empty: the shipped
      table for porosity.
  wind_speed:
    default: 0.0
    unit: m/s
    min: -50.0
    max: 50.0
    description: >-
      Steady horizontal wind toward +y' (world x) at wind_reference_height; negative: toward -y'
      (model 'spatial': toward wind_direction).
  wind_reference_height:
    default: 10.0
    unit: m
    min: 0.1
    max: 1000.0
    description: "Height above the ground at which the steady wind has wind_speed (power_law profile)."
  wind_profile:
    default: uniform
    unit: ""
    choices: [uniform, power_law]
    description: >-
      'uniform': wind_speed at every height; 'power_law': wind_speed (h / wind_reference_height)^
      wind_exponent, h the canopy's height above the ground, zero at h <= 0.
  wind_exponent:
    default: 0.14285714285714285
    unit: "1"
    min: 0.0
    max: 1.0
    description: "Exponent of the power_law wind profile (1/7 for open terrain)."
  wind_vertical:
    default: 0.0
    unit: m/s
    min: -20.0
    max: 20.0
    description: "Steady vertical wind, positive upward (w_x' = -w_up in the report's axes)."
  wind_direction:
    default: 0.0
    unit: deg
    min: -360.0
    max: 360.0
    description: >-
      Model 'spatial': the direction the steady wind and the horizontal gusts blow toward, degrees
      clockwise from north (east = w sin psi, north = w cos psi; 0: toward north, 90: toward east); the turbulence's
      longitudinal component is along it, its lateral one perpendicular. The planar model's dynamics
      ignore it (the planar flight lies in the wind's vertical plane).
  turbulence:
    default: none
    unit: ""
    choices: [none, light, moderate, severe]
    description: >-
      Dryden turbulence (MIL-HDBK-1797 / MIL-F-8785C), longitudinal along y' and vertical (model
      'spatial': longitudinal toward wind_direction, lateral across it, horizontal, and vertical):
      W20 = 15, 30 and 45 kt for light, moderate and severe; 'none': no turbulence.
  turbulence_seed:
    default: 0
    unit: "1"
    min: 0
    max: 4294967295
    description: >-
      Seed of the turbulence's white noise, an integer (same seed and integration step: the same
      turbulence; different seeds: independent).
  model:
    default: planar
    unit: ""
    choices: registry
    read_only: true
    description: >-
      The model of the descent, one of the model registry's (parachute_sim.physics.registry):
      'planar', the report's (the motion in one vertical plane), 'spatial', the same system in three
      dimensions (attitude quaternion, angular velocity vector; coning, gliding, swinging out of any
      one plane), 'point_mass', the load and the canopy as one point with the drag area C_D0 S (no
      swing). Read-only in the node.
  axial_inertia_radius_sq:
    default: 0.5
    unit: m^2
    min: 0.0
    max: 100.0
    description: >-
      Square of the canopy's radius of inertia i_a^2 about its own axis (model 'spatial': the
      apparent inertia about C is m_c diag(i_c^2, i_c^2, i_a^2) in body axes); only matters when
      the parachute spins.
  azimuth0:
    default: 0.0
    unit: rad
    min: -6.283185307179586
    max: 6.283185307179586
    description: >-
      Model 'spatial': direction of the initial deflection gamma0, counter-clockwise from east (as
      REP 103 measures yaw); 0: toward east, the planar model's plane.
  omega0_vertical:
    default: 0.0
    unit: rad/s
    min: -10.0
    max: 10.0
    description: >-
      Model 'spatial': initial angular velocity about the world's vertical axis (counter-clockwise
      seen from above), the start of a coning motion.
  origin_latitude:
    default: 0.0
    unit: deg
    min: -90.0
    max: 90.0
    description: >-
      Geodetic latitude (WGS-84) of the ground point under the world frame's origin (the release
      point's ground point at the start); places the drop on Earth for the geodetic outputs, the
      flight itself does not depend on it.
  origin_longitude:
    default: 0.0
    unit: deg
    min: -180.0
    max: 180.0
    description: >-
      Geodetic longitude (WGS-84, east positive) of the ground point under the world frame's origin.
  origin_height:
    default: 0.0
    unit: m
    min: -500.0
    max: 9000.0
    description: >-
      Height of the ground point under the world frame's origin above the WGS-84 ellipsoid (the
      ground's, not the release altitude, which is altitude above it).
  canopy:
    default: ""
    unit: ""
    read_only: true
    description: >-
      A parachute file (config/canopies/README.md): a shipped canopy's name (guide_surface, t10) or
      a file's path. Its geometry, coefficients, apparent mass, fill constant, exponent,
      over-inflation and reefing stages take the place of those parameters' defaults (a value given
      beside it wins; a drag-body canopy flies its own table). "": the parameters as given.
  start:
    default: steady
    unit: ""
    choices: [steady, release]
    read_only: true
    description: >-
      How the flight starts: 'steady', at steady descent under the open canopy (the report's start),
      or 'release', from an aircraft: free fall, deployment, inflation with its opening load, then
      the open canopy (docs/drop.md). Model 'point_mass' flies 'release'; the planar and spatial
      models start at steady descent. Read-only in the node.
  release_speed:
    default: 60.0
    unit: m/s
    min: 0.0
    max: 300.0
    description: >-
      start 'release': the load's airspeed at release (the aircraft's airspeed; 0: a hover).
  release_heading:
    default: 0.0
    unit: deg
    min: -360.0
    max: 360.0
    description: >-
      start 'release': where the aircraft flies toward at release, clockwise from north.
  release_flight_path:
    default: 0.0
    unit: deg
    min: -90.0
    max: 90.0
    description: >-
      start 'release': the aircraft's flight-path angle at release, positive climbing (0: level).
  load_drag_area:
    default: 0.5
    unit: m^2
    min: 0.0
    max: 100.0
    description: >-
      start 'release': drag area C_D S of the load and the packed parachute as one body, in free fall
      and during deployment (about 0.5 m^2 for a person or a small container; representative).
  deploy_trigger:
    default: time
    unit: ""
    choices: [time, altitude, manual]
    description: >-
      start 'release': what deploys the parachute: 'time', deploy_delay after release (a static
      line is a short delay); 'altitude', at the first integration step at or below deploy_altitude;
      'manual', a deploy event (a scenario file's, or the node's ~/deploy service).
  deploy_delay:
    default: 1.0
    unit: s
    min: 0.0
    max: 600.0
    description: "deploy_trigger 'time': time from release to deploy."
  deploy_altitude:
    default: 300.0
    unit: m
    min: 0.0
    max: 20000.0
    description: "deploy_trigger 'altitude': the load's altitude above the ground at deploy."
  deployment_time:
    default: 1.0
    unit: s
    min: 0.0
    max: 60.0
    description: >-
      start 'release': time from deploy to line stretch, while the lines pay out (the pack's drag as
      in free fall plus pilot_drag_area).
  pilot_drag_area:
    default: 0.1
    unit: m^2
    min: 0.0
    max: 50.0
    description: >-
      start 'release': drag area of the pilot chute (or deployment bag) pulling the lines out during
      deployment, and the canopy's drag area at line stretch, where its fill starts.
  drogue:
    default: ""
    unit: ""
    read_only: true
    description: >-
      start 'release': a drogue's parachute file (a shipped canopy's name or a path; "": none). The
      drogue deploys first, at deploy_trigger; at main_trigger it is released and the main canopy
      deploys at once.
  main_trigger:
    default: time
    unit: ""
    choices: [time, altitude, manual]
    description: >-
      With a drogue: what releases it and deploys the main: 'time', main_delay after the drogue's
      deploy; 'altitude', at the first integration step at or below main_altitude; 'manual', a
      deploy event (a scenario's, or the node's ~/deploy).
  main_delay:
    default: 5.0
    unit: s
    min: 0.0
    max: 600.0
    description: "main_trigger 'time': time from the drogue's deploy to the main's."
  main_altitude:
    default: 300.0
    unit: m
    min: 0.0
    max: 20000.0
    description: "main_trigger 'altitude': the load's altitude above the ground at the main's deploy."
  nominal_diameter:
    default: 9.7
    unit: m
    min: 0.1
    max: 200.0
    description: >-
      Nominal diameter D0 of the canopy (its fill time is fill_constant D0 / v at line stretch); the
      guide-surface canopy's (config/canopies/guide_surface.yaml).
  fill_constant:
    default: 8.0
    unit: "1"
    min: 0.01
    max: 100.0
    description: >-
      Fill constant n of the canopy: the fill time is t_f = n D0 / v_ls (v_ls the airspeed at line
      stretch); the guide-surface canopy's (representative).
  inflation_exponent:
    default: 2.0
    unit: "1"
    min: 0.05
    max: 20.0
    description: >-
      Exponent j of the drag area's growth in the fill, (C_D S)(t) = (C_D S)_ls + ((C_D S)_open -
      (C_D S)_ls) ((t - t_ls) / t_f)^j.
  overinflation:
    default: 1.0
    unit: "1"
    min: 1.0
    max: 3.0
    description: >-
      Over-inflation C_k: the fill's curve goes on to C_k (C_D S)_open, then ramps back to
      (C_D S)_open over overinflation_time (1: none).
  overinflation_time:
    default: 0.0
    unit: s
    min: 0.0
    max: 60.0
    description: "Time of the ramp back from the over-inflation peak to the open drag area."

# Parameters of the ROS node only (parachute_sim_node). `read_only: true`: set at start only.
node:
  real_time_factor:
    default: 1.0
    unit: "1"
    min: 0.0
    max: 10000.0
    description: >-
      Simulation seconds per wall-clock second: 1 real time, > 1 accelerated, 0 as fast as possible.
  publish_rate:
    default: 50.0
    unit: Hz
    min: 0.1
    max: 1000.0
    description: >-
      Publish rate in Hz of simulation time.
  integration_step:
    default: 0.02
    unit: s
    min: 0.0001
    max: 0.1
    description: >-
      Longest fixed RK4 integration step in s of simulation time; each publish period is split into
      equal steps no longer than this (0.02 s keeps gamma within 1e-8 rad of an adaptive reference
      over 60 s; see BENCHMARKS.md).
  duration:
    default: 0.0
    unit: s
    min: 0.0
    max: 10000000.0
    description: "Simulation time after which the node ends the run and exits; 0 = no limit."
  auto_reset:
    default: false
    unit: ""
    description: "At ground contact restart from steady descent (true) or end the run and exit (false)."
  publish_clock:
    default: true
    unit: ""
    read_only: true
    description: "Publish the simulation time on /clock (for nodes with use_sim_time:=true)."
  frame_id:
    default: world
    unit: ""
    description: "frame_id of the published poses and twists (REP 103, ENU; motion in the x-z plane)."
  visualization_rate:
    default: 10.0
    unit: Hz
    min: 0.0
    max: 1000.0
    description: >-
      Rate of ~/markers, ~/trajectory, ~/canopy/trajectory, ~/load/transform, ~/canopy/transform
      and /tf in Hz of simulation time; 0 = off.
  trail_length:
    default: 60.0
    unit: s
    min: 0.0
    max: 3600.0
    description: "Simulation time covered by the trails ~/trajectory (load) and ~/canopy/trajectory."
  load_frame:
    default: load
    unit: ""
    description: >-
      Child frame of ~/load/transform and /tf (the load pose), prefixed with the node's namespace
      when it has one (/drop1: drop1/load).
  canopy_frame:
    default: canopy
    unit: ""
    description: >-
      Child frame of ~/canopy/transform and /tf (the canopy pose), prefixed with the node's
      namespace when it has one.
  diagnostics_rate:
    default: 1.0
    unit: Hz
    min: 0.01
    max: 100.0
    description: "Rate of /diagnostics in Hz of simulation time."
  gust.delta_gamma:
    default: 0.25
    unit: rad
    min: -1.5
    max: 1.5
    description: "Gamma kick Delta gamma applied by the ~/apply_gust service."
  gust.delta_omega:
    default: 0.0
    unit: rad/s
    min: -10.0
    max: 10.0
    description: "Angular velocity kick Delta omega applied by the ~/apply_gust service."
  gust.azimuth:
    default: 0.0
    unit: rad
    min: -6.283185307179586
    max: 6.283185307179586
    description: >-
      Model 'spatial': the direction of the ~/apply_gust kick, counter-clockwise from east (as REP
      103 measures yaw): the system turns about the load point around the horizontal axis
      perpendicular to it, tilting the axis toward it by Delta gamma. The planar model kicks in its
      plane and ignores it.
  record:
    default: true
    unit: ""
    read_only: true
    description: "Record every published topic to an MCAP file."
  record_path:
    default: ""
    unit: ""
    read_only: true
    description: >-
      MCAP file to record to; empty: a new file parachute_sim_YYYYmmdd_HHMMSS.mcap in the working
      directory.
  foxglove_port:
    default: 0
    unit: ""
    min: 0
    max: 65535
    read_only: true
    description: >-
      TCP port of the live Foxglove WebSocket server (foxglove-sdk): every topic the node publishes,
      the same CDR bytes with ros2msg schemas as in the recording, for Foxglove's "Open connection"
      (8765 is Foxglove's default); 0 = no server.
  foxglove_address:
    default: "127.0.0.1"
    unit: ""
    read_only: true
    description: >-
      Address the Foxglove WebSocket server listens on (with foxglove_port): 127.0.0.1 this machine
      only, 0.0.0.0 every interface.
  wind_gust.amplitude:
    default: 3.0
    unit: m/s
    min: -50.0
    max: 50.0
    description: >-
      Signed amplitude A of the 1-cosine gust started by the ~/apply_wind_gust service (negative:
      toward -y', or downward).
  wind_gust.duration:
    default: 4.0
    unit: s
    min: 0.01
    max: 1000.0
    description: "Duration D of the 1-cosine gust started by the ~/apply_wind_gust service."
  wind_gust.direction:
    default: horizontal
    unit: ""
    choices: [horizontal, vertical]
    description: >-
      Direction of the 1-cosine gust started by the ~/apply_wind_gust service: 'horizontal' (along
      y', world x; model 'spatial': toward wind_direction) or 'vertical' (up).
  scenario_file:
    default: ""
    unit: ""
    read_only: true
    description: >-
      Scenario file (YAML: start parameters and a timeline of kick, wind_gust, set and reset events)
      played in simulation time; empty: none.
