# The lightest column for paper 000's line: the I-beam flange width and thickness of the
# lightest steel section that keeps the end effector's twist-induced deflection below
# 5 mm during the conventional line move (the paper's column: about 0.1 m).
# A stiff column needs fewer lumped segments for RK4 at 10 us (the fastest segment mode
# scales with N^2 and the stiffness): 10 segments here.
# Run: hscara optimize studies/column-section.yaml -o column.db
format: 1
name: column-section
scenario: line-conventional
set:
  plant.column.section: ibeam
  plant.column.segments: 10
optimize:
  algorithm: cobyla
  variables:
    plant.column.flange_width_m: {min: 0.06, max: 0.3, start: 0.2}
    plant.column.flange_thickness_m: {min: 0.008, max: 0.045, start: 0.03}
  objective:
    minimize: column_mass
  constraints:
    max_twist_deflection: {max: 0.005}
  budget: {evaluations: 80}
  tolerance: {x_rel: 1e-4}
metrics: [column_mass, max_twist_deflection, max_twist, rms_path_error]
