"""arm3dof's own small raster renderer on Pillow, for figures written as PNG files without
importing matplotlib: :mod:`.canvas` (a supersampled image: text, antialiased polylines with
dashes, fills, markers, clipping), :mod:`.paths` (polylines: finite runs, clipping, thinning,
dashes), :mod:`.ticks` (matplotlib's default tick locations and labels) and :mod:`.axes` (a
framed axes: data transform, ticks, grid, labels, title; and a legend of line, patch and
marker entries)."""
