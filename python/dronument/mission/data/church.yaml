# The default documentation mission in the procedural church: eleven objects of interest at
# 1 mm/px and <= 30 deg incidence. Plan it with `dronument mission plan`, fly it with
# `dronument mission fly` (people walking the nave, the chandeliers' ropes in place).
name: church default
world: church
tasks:
  # The frescoes from 4 m (0.65 mm/px at normal incidence): a larger footprint, fewer shots.
  - technique: photogrammetry
    gsd_mm_per_px: 1.0
    max_incidence_deg: 30
    standoff_m: 4.0
    objects:
      - vault fresco west
      - vault fresco centre
      - vault fresco east lunette
  - technique: photogrammetry
    gsd_mm_per_px: 1.0
    max_incidence_deg: 30
    objects:
      - retable
      - organ
  - technique: reconstruction
    gsd_mm_per_px: 1.0
    max_incidence_deg: 30
    objects:
      - capital north x10
      - capital north x15
      - capital south x15
      - capital south x20
  # The statue stands in the south aisle, the pulpit beside a chandelier's rope: a nearer camera
  # keeps the one between the pillars and the other off the rope.
  - technique: reconstruction
    gsd_mm_per_px: 1.0
    max_incidence_deg: 30
    standoff_m: 1.8
    objects:
      - pulpit
      - statue 2
fly:
  seeds: 20
  people: 4
