# ROS 2 parameters file of parachute_sim_node: every parameter with its default.
# Generated from config/parameters.yaml by tools/write_ros_params.py; the units and
# allowed values are in that file (and in each parameter's descriptor).
/**:
  ros__parameters:
    load_mass: 100.0  # [kg]
    apparent_mass: 100.0  # [kg]
    line_length: 9.1  # [m]
    canopy_radius: 3.0  # [m]
    inertia_radius_sq: 0.344  # [m^2]
    porosity: 0.096  # [1]
    atmosphere: "constant"
    air_density: 1.225  # [kg/m^3]
    altitude: 1000.0  # [m]
    gravity: 9.81  # [m/s^2]
    gamma0: 0.25  # [rad]
    omega0: 0.0  # [rad/s]
    coefficients_file: ""
    wind_speed: 0.0  # [m/s]
    wind_reference_height: 10.0  # [m]
    wind_profile: "uniform"
    wind_exponent: 0.14285714285714285  # [1]
    wind_vertical: 0.0  # [m/s]
    wind_direction: 0.0  # [deg]
    turbulence: "none"
    turbulence_seed: 0  # [1]
    model: "planar"
    axial_inertia_radius_sq: 0.5  # [m^2]
    azimuth0: 0.0  # [rad]
    omega0_vertical: 0.0  # [rad/s]
    origin_latitude: 0.0  # [deg]
    origin_longitude: 0.0  # [deg]
    origin_height: 0.0  # [m]
    canopy: ""
    start: "steady"
    release_speed: 60.0  # [m/s]
    release_heading: 0.0  # [deg]
    release_flight_path: 0.0  # [deg]
    load_drag_area: 0.5  # [m^2]
    deploy_trigger: "time"
    deploy_delay: 1.0  # [s]
    deploy_altitude: 300.0  # [m]
    deployment_time: 1.0  # [s]
    pilot_drag_area: 0.1  # [m^2]
    drogue: ""
    main_trigger: "time"
    main_delay: 5.0  # [s]
    main_altitude: 300.0  # [m]
    nominal_diameter: 9.7  # [m]
    fill_constant: 8.0  # [1]
    inflation_exponent: 2.0  # [1]
    overinflation: 1.0  # [1]
    overinflation_time: 0.0  # [s]
    real_time_factor: 1.0  # [1]
    publish_rate: 50.0  # [Hz]
    integration_step: 0.02  # [s]
    duration: 0.0  # [s]
    auto_reset: false
    publish_clock: true
    frame_id: "world"
    visualization_rate: 10.0  # [Hz]
    trail_length: 60.0  # [s]
    load_frame: "load"
    canopy_frame: "canopy"
    diagnostics_rate: 1.0  # [Hz]
    gust.delta_gamma: 0.25  # [rad]
    gust.delta_omega: 0.0  # [rad/s]
    gust.azimuth: 0.0  # [rad]
    record: true
    record_path: ""
    foxglove_port: 0
    foxglove_address: "127.0.0.1"
    wind_gust.amplitude: 3.0  # [m/s]
    wind_gust.duration: 4.0  # [s]
    wind_gust.direction: "horizontal"
    scenario_file: ""
