# The per-axle controller of the four-axle locomotive (issue 17, docs/four_axle.md): Theorem 3 with
# the EP07 gains of Sec. 3 (../ep07_controller.yaml) and the nominal model of one axle of the
# locomotive: M is the share of the vehicle mass (locomotive 80 t + trailing load 400 t) one axle
# drives, N_0 the axle load 20 t g.
# The braking safety's envelope is on (issue 14, docs/four_axle.md "Braking"): without it axle 1
# braking into the wet patch turned backwards (omega down to -11.4 rad/s) in every preset but
# coordinated+lead_margin; even the bang-bang bound does, so only a braking torque limited before the
# edge keeps it. Traction is untouched (the envelope acts only while s_d < 0).
/**:
  ros__parameters:
    base_params_file: ep07_controller.yaml
    law: theorem3
    s_d: 0.1
    limits: {brake_envelope: true}
    model:
      mass_kg: 120000.0
      normal_force_n: 196133.0
