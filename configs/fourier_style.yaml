# Normal -> tired walk by Fourier coefficients (Unuma et al. 1995): each walk's cycle is
# found, decomposed into 8 harmonics per degree of freedom, phase-aligned, and mixed.
# s = 0 is the normal walk's cycle, s = 1 the tired walk's, s = 0.5 half way, and
# s = 1.5 extrapolates ("more tired than tired"). Each output loops seamlessly for the
# length of walk.bvh. Blending joint angles is not linear in foot positions, so the
# root's velocity is taken from the planted feet (plant_feet) to keep them from
# sliding, and then the legs hold each plant by IK (fix-feet). The reports (period,
# chosen cycle, residual, foot slide, plants held) go to the manifest.
version: 1
inputs:
  walk: ../data-samples/walk.bvh
  tired: ../data-samples/walk_tired.bvh
steps:
  - id: tired_0
    op: fourier-style
    with: {a: walk, b: tired, s: 0.0, plant_feet: true}
  - id: tired_half
    op: fourier-style
    with: {a: walk, b: tired, s: 0.5, plant_feet: true}
  - id: tired_1
    op: fourier-style
    with: {a: walk, b: tired, s: 1.0, plant_feet: true}
  - id: tired_more
    op: fourier-style
    with: {a: walk, b: tired, s: 1.5, plant_feet: true}
outputs:
  tired_0: walk_tired_s0.bvh
  tired_half: walk_tired_s0.5.bvh
  tired_1: walk_tired_s1.bvh
  tired_more: walk_tired_s1.5.bvh
