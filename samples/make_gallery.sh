#!/usr/bin/env bash
# Regenerates every picture in samples/ (run from anywhere, after `pip install .`).
set -euo pipefail
cd "$(dirname "$0")"
S="--size 640x480"
set -x
surfcli plot "sin(x)*cos(y)" --shade gouraud $S -o plot-gouraud.png
surfcli plot "sin(x)*cos(y)" --shade flat --grid 30x30 $S -o plot-flat.png
surfcli plot "exp(-(x^2+y^2)/8)*cos(x)*sin(y)*3" --x -6:6 --y -6:6 --color "#e8a33d" --azimuth 30 --elevation 40 $S -o plot-bumps.png
surfcli plot "x^2+y^2 < 1 ? 1/0 : log(x^2+y^2)" --x -3:3 --y -3:3 --color teal --elevation 55 $S -o plot-log.png
surfcli plot "5*besj0(hypot(x,y))" --x -12:12 --y -12:12 --grid 200x200 --color "#c05a3c" --elevation 35 $S -o plot-bessel.png
surfcli param "(2+cos(v))*cos(u)" "(2+cos(v))*sin(u)" "sin(v)" --u 0:2*pi --v 0:2*pi $S -o param-torus.png
surfcli param "u*cos(v)" "u*sin(v)" "v/3" --u -1:1 --v 0:4*pi --back-color orange --azimuth 20 $S -o param-helicoid.png
surfcli param "(1+v/2*cos(u/2))*cos(u)" "(1+v/2*cos(u/2))*sin(u)" "v/2*sin(u/2)" --u 0:2*pi --v -1:1 --grid 20x20 --back-color orange $S -o param-moebius.png
surfcli render meshes/bunny.ply $S -o render-bunny.png
surfcli render meshes/fandisk.obj --shade flat --azimuth 30 $S -o render-fandisk-flat.png
surfcli render meshes/suzanne.ply --azimuth -90 --elevation 10 --color "#c8b4a0" $S -o render-suzanne.png
surfcli render meshes/Duck.glb --color gold $S -o render-duck.png
surfcli render meshes/torus.STL --light "ambient 0.15" --light "point pos=0,0,3 space=camera color=#ffd9a0" --light "directional dir=1,1,0.3 intensity=0.3 color=#a0c0ff" $S -o render-torus-lights.png
# styles and hidden-surface methods (issue 3)
T='(2+cos(v))*cos(u)'; T2='(2+cos(v))*sin(u)'; T3='sin(v)'; TR="--u 0:2*pi --v 0:2*pi"
surfcli plot "sin(x)*cos(y)" --style wireframe --grid 30x30 $S -o style-wireframe.png
surfcli plot "sin(x)*cos(y)" --style lines --lines 20x20 $S -o style-lines.png
surfcli param "$T" "$T2" "$T3" $TR --style surface+lines --lines 36x12 --line-color "#402010" $S -o style-surface-lines.png
surfcli param "$T" "$T2" "$T3" $TR --style surface+wireframe --grid 36x18 --shade flat $S -o style-surface-wireframe.png
surfcli param "cos(u)*cos(v)" "sin(u)*cos(v)" "sin(v)" --u 0:2*pi --v -pi/2:pi/2 --style lines --lines 24x13 --no-hide-lines --depth-cue 0.85 $S -o style-lines-depth-cue.png
surfcli param "$T" "$T2" "$T3" $TR --back-color orange --elevation 40 --hidden zbuffer $S -o hidden-zbuffer.png
surfcli param "$T" "$T2" "$T3" $TR --back-color orange --elevation 40 --hidden painter $S -o hidden-painter.png
surfcli param "$T" "$T2" "$T3" $TR --back-color orange --elevation 40 --hidden none $S -o hidden-none.png
surfcli param "$T" "$T2" "$T3" $TR --back-color orange --elevation 40 --hidden none --cull back $S -o hidden-none-cull-back.png
# per-pixel shading, colour maps and textures (issue 9)
surfcli render meshes/bunny.ply --shade phong --specular 0.6 --shininess 30 --color "#b0b8c8" $S -o render-bunny-phong.png
surfcli plot "sin(x)*cos(y)" --colormap viridis --shade phong $S -o plot-colormap.png
surfcli plot "5*besj0(hypot(x,y))" --x -12:12 --y -12:12 --grid 200x200 --colormap gnuplot --elevation 35 $S -o plot-gnuplot-palette.png
surfcli param "(2+cos(v))*cos(u)" "(2+cos(v))*sin(u)" "sin(v)" --u 0:2*pi --v 0:2*pi --colormap turbo --color-by "v" --shade phong $S -o param-torus-colormap.png
surfcli render meshes/fuze.obj --shade phong $S -o render-fuze.png
surfcli render meshes/capsule.obj --azimuth 30 --elevation 15 $S -o render-capsule.png
surfcli render meshes/Duck.glb --shade phong $S -o render-duck-texture.png
surfcli plot "sin(x)*cos(y)" --texture meshes/capsule0.jpg --shade phong $S -o plot-texture.png
# transparency and transparent backgrounds (issue 10)
surfcli param "$T" "$T2" "$T3" $TR --style surface+lines --lines 36x12 --opacity 0.55 --color "#2f6fd0" --back-color "#ff8c1a" --line-color "#1a1a1a" --shade phong --elevation 35 $S -o param-torus-transparent-lines.png
surfcli render meshes/Duck.glb --background none --shade phong $S -o render-duck-transparent-background.png
# shadows and the floor (issue 10)
L="directional dir=1,-0.6,1.3 space=world"
surfcli render meshes/bunny.ply --floor --shadows --light "$L" $S -o shadows-bunny.png
surfcli render meshes/bunny.ply --floor --shadows --light "$L" --shadow-softness 4 $S -o shadows-bunny-soft.png
surfcli param "$T" "$T2" "$T3" $TR --floor --shadows --shade phong --light "point pos=1,-1.5,4.5 space=world" --zoom 0.7 $S -o shadows-torus-point.png
surfcli param "$T" "$T2" "$T3" $TR --floor --shadows --opacity 0.4 --shade phong --specular 0.8 --shininess 60 --color "#8cc8e6" --light "directional dir=0.5,-0.6,1.2 space=world" --light "directional dir=-1,0.3,0.6 intensity=0.3" --elevation 35 --zoom 0.8 $S -o shadows-torus-glass.png
# axes, labels, colour bar, contours, several surfaces, poles (issue 11)
surfcli plot "x*exp(-x^2-y^2)" --x -2:2 --y -2:2 --colormap viridis --contours 10 --contour-labels --contour-base --title "x·exp(−x²−y²)" --clabel "z" $S -o plot-colorbar-contours.png
surfcli plot "sin(x)*cos(y)" --axes panes --colormap coolwarm --zlabel "height" --title "sin(x) cos(y)" $S -o plot-panes.png
surfcli plot "x^2-y^2" "2*x*y" --x -2:2 --y -2:2 --azimuth -50 $S -o plot-two-surfaces.png
surfcli plot "1/(x^2+y^2)" --x -2:2 --y -2:2 $S -o plot-pole.png
surfcli plot "sin(x/100)*cos(y/100)" --x 0:1000 --y 0:1000 --xlabel "x (m)" --ylabel "y (m)" $S -o plot-aspect-box.png
