# The HIPHAD tracking plate (thesis ch. 4, Fig. 4.7a): four black circles on white, of diameters
# 3.03, 3.08, 3.5 and 4 mm. Positions are in the plate frame, mm: x to the right and y downward as the
# camera sees the printed side (z points away from the camera).
#
# Why this rectangle (30 mm x 20 mm, centres on the corners):
# - id = diameter rank (0 = 3.03 mm ... 3 = 4 mm). 3.03 and 3.08 mm differ by 1.6 %, i.e. ~0.5 px at
#   ~0.1 mm/px, less than the 2 % scale change across the plate under a 20 deg tilt, so size cannot tell
#   them apart; the rectangle does: 3.03 and 3.08 share a LONG side, 3.03 and 3.5 a SHORT side.
# - The long:short ratio is 3:2. A relabelling by a 90 deg turn would need the sides to match within the
#   identification tolerance, but they differ by 50 % (tilts <= 20 deg change the ratio by <= 6 %).
# - Diagonal partners are 3.03 <-> 4 (+32 %) and 3.08 <-> 3.5 (+14 %): the 180 deg relabelling, the one
#   symmetry geometry alone cannot break, swaps diameters by >= 14 %, far beyond the 6 % size tolerance.
#   The mirror relabellings are excluded by orientation (the printed side faces the camera) and would
#   swap 3.5 <-> 4 or 3.03 <-> 3.5 anyway. So every relabelling of the rectangle changes some circle's
#   size by >= 14 %, and the two near-equal circles are told apart by position only.
# - 30 mm x 20 mm is ~300 x 200 px at 0.1 mm/px: with ~0.004 px centre noise the rectangle sides give
#   the image scale to ~2e-5, and the plate still fits with a wide margin in the 130 mm field of view.
# - Gaps between circle edges are >= 16 mm, so blur or dust cannot merge two circles.
name: hiphad-four-circle
circles:
  - {id: 0, x_mm: 0.0,  y_mm: 0.0,  diameter_mm: 3.03}
  - {id: 1, x_mm: 30.0, y_mm: 0.0,  diameter_mm: 3.08}
  - {id: 2, x_mm: 0.0,  y_mm: 20.0, diameter_mm: 3.5}
  - {id: 3, x_mm: 30.0, y_mm: 20.0, diameter_mm: 4.0}
