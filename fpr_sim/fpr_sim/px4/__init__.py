"""PX4 in the loop: the SITL file (`hil_config`), the HIL MAVLink link (`hil_link`), the lockstep loop
(`hil_loop`), the rotors (`rotor_model`) and the emulated sensors (`sensor_models`)."""
