"""arm3dof's own small raster renderer on Pillow, for figures written as PNG files without
importing matplotlib: :mod:`.canvas` (a supersampled image: text, antialiased polylines with
dashes, fills, markers, clipping), :mod:`.ticks` (matplotlib's default tick locations and
labels), :mod:`.axes` (a framed axes: data transform, ticks, grid, labels, title) and
:mod:`.legend` (a legend of line, patch and marker entries)."""
