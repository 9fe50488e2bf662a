# The dissertation's board (ch. 6.4.1): 5 x 6 internal corners, 30 mm squares. Kalibr format.
target_type: 'checkerboard'
targetCols: 5
targetRows: 6
rowSpacingMeters: 0.03
colSpacingMeters: 0.03
