"""Accuracy and speed of bead detection on synthetic photos, side by side with
cv2.HoughCircles.

For every style of `imaging.synthetic` at 26, 48 and 88 px per bead (the lab's
28 mm cell, 900 beads of d = 1.000 +- 0.005 mm, gap 1.15 d: projections overlap
up to 0.011 d), plus a
stress case with a 1.44 d gap (overlaps up to 0.10 d), prints per photo:
centroid rms error (px and d), recall and precision (a match within d/4),
phi error in the window 4 mm inside walls, floor and free surface, and
seconds per megapixel on one core; then the same for cv2.HoughCircles, and
the peak memory of one worker on a 12-megapixel photo.

HoughCircles is tuned fairly: told the bead radius to +-10%, the minimum
centre distance, and given the true cell geometry (walls, floor, scale) for
its phi, so only its centroids are judged; its method (HOUGH_GRADIENT or
HOUGH_GRADIENT_ALT), Canny threshold and accumulator threshold are chosen by
the best F1 score, then the lowest rms, on a separate tuning photo (another
packing and noise seed) of the same style and size.

Run:  python benchmarks/imaging_accuracy.py            (~4 min on one core)
      python benchmarks/imaging_accuracy.py --quick    (26 and 48 px only)
      python benchmarks/imaging_accuracy.py --rig      (~5 min: the rig table)
      python benchmarks/imaging_accuracy.py --rig --seed 11 0 23
                                                       (~13 min: three packings, phi_err's
                                                        calibration over all)
      python benchmarks/imaging_accuracy.py --rig --styles front --sizes 48 --effects all
                                                       (rows of it)
      python benchmarks/imaging_accuracy.py --rig --camera
                                                       (through the camera's model)
      python benchmarks/imaging_accuracy.py --rig --lens --seed 11 0 23
                                                       (with the lens the EXIF states)
      python benchmarks/imaging_accuracy.py --rig --lens --seed 11 0 23 --run 8
                                                       (~45 min: each photo in the frame
                                                        of a run of 8 taps by its rig)
      python benchmarks/imaging_accuracy.py --small-cell [--sizes 48]
                                                       (~1 min: a 12 mm cell's photos)

The rig table (`--rig`): photos of the paper's whole cell as a rig takes them,
drawn by `imaging.synthetic_rig` (a second renderer, written apart from the
first and from the detector): 28 mm, 900 beads, walls 4 mm thick with their
outer faces, frame, clamps, table, glare lines and specks in view; front,
back and ring light with random lamp, spot and ring settings; 26 and 48 px
per bead; each effect alone (rotation 3 and -1.5 degrees, keystone 2
degrees, barrel k1 = -0.02 over the half-diagonal, JPEG 60, bead sd 1%) and
all together. Per photo: status, recall and precision within d/4, centroid
rms and mean bias (x, y) in d in the cell's frame, phi - true phi in the
true window, the photo's phi_err, CPU s/MPix; HoughCircles beside it (tuned
per style and size on a rig photo of another seed, scored through the true
camera). Then the counts of photos measured, of photos marked ok with
|phi - true phi| > 5e-4, and the rms phi error against the rms phi_err.
Before the rig path (commit 6923b29) every one of the 48 photos ended in
status error (walls found on outer faces or the frame: "beads look 0.75 mm
across", "no cell walls found", "no room for a window").

In the frame of a run (`--rig --lens --seed 11 0 23 --run 8`, ~45 min): every
photo measured in the frame `imaging.fit_run_frame` fits over it and 7 more
taps by its rig (tapbed process's way for a camera that stays put): 144 of
144 ok, recall = precision = 1, centroid rms <= 0.0039 d (pooled per effect
0.0020-0.0026 d), |phi - true phi| <= 1.9e-4, none beyond 1.2 phi_err;
phi_err 2.2x the rms phi error (97% within one phi_err, 100% within two;
front 1.8x, back 2.7x, ring 2.1x); the walls 0.081-0.103 px rms too far or
too near apart over each seed's 36 photos square to the camera, as alone.
The same after the back-lit crystals' threefold test (commit 02cfe4c): 144
ok, centroid rms <= 0.0039 d, |phi error| <= 1.9e-4, phi_err 2.2x (front
1.8x, back 2.7x, ring 2.0x); alone (`--lens`, no `--run`) 144 ok, rms <=
0.0046 d but one photo's 0.0060 d, |phi error| <= 2.4e-4, phi_err 1.9x.
Without the lens (`--run 8`): 108 ok (rms <= 0.0036 d, |phi error| <=
1.9e-4), the 36 keystone photos warnings as alone (rms up to 0.019 d,
|phi error| up to 9.1e-4, within 1.9 phi_err), none ok and wrong, 1.1x.
With a hole's match on a back-lit interstice dropped at once (commit
89b6181): `--lens` and `--lens --run 8` on seeds 11, 0, 23 as above. On
two packings none of the settings were chosen on (`--rig --lens --seed 5
7`, ~8 min): 96 of 96 with recall = precision = 1 (95 before: seed 5's
back-lit barrel photo at 26 px a warning, three beads missed), phi_err
1.3x (83% within one, 99% within two; front 1.6x, back 1.0x, ring 2.0x),
|phi error| <= 3.0e-4 and rms <= 0.005 d on 95; one ok and wrong, seed 5's
back-lit keystone photo at 26 px (phi 5.6e-4 low against phi_err 2.1e-4,
rms 0.011 d): a glare line along the upper part of the left wall moves its
edge 0.2-0.36 px outward, and the walls' convergence reads 0.258 degrees
against 0.224 (0.233 with the glare lines left out of the same photo).
In the frame of a run (`--rig --lens --seed 5 7 --run 8`, ~30 min): 96 of
96 ok, recall = precision = 1, |phi error| <= 3.1e-4, rms <= 0.005 d but
seed 5's back-lit barrel photo at 26 px (0.0051 d), none ok and wrong (the
glare photo -2.3e-4), phi_err 1.5x (86% within one, 100% within two; front
2.0x, back 1.1x, ring 2.8x).
`--rig --lens --packings` (48 packings, a photo each): 48 ok, recall =
precision = 1, rms <= 0.0049 d, |phi error| <= 2.6e-4, phi_err 1.4x (83%
within one, 100% within two; front 1.8x, back 1.1x, ring 1.8x).

Last rig runs (`OMP_NUM_THREADS=1 python benchmarks/imaging_accuracy.py --rig
--seed 11 0 23`, ~13 min, then `--packings`, `--camera`; 2 cores), with the
packings' beads left in mid-air landed, the cell's span raised over a match
near its top, what rests on nothing held up from the floor dropped, faint
matches none, the closer hole search where a deep hole is left, and the
contacts' stretch as uncertain as their scatter shows (commits d32288a-
6e5f043):
  (After phi_err took the centroids' rms error, over both axes, as one
  axis's across each window edge, and the edges kept under back light as
  carrying a quarter of their disagreement with the silhouettes, 0fb71ca:
  every figure the same but phi_err's calibration, seeds 11, 0, 23 1.1x over
  the 144 (87% within one phi_err, 100% within two; front 1.1x, back 1.1x,
  ring 1.3x); --lens 1.9x (94%, 100%; front 1.7x, back 2.2x, ring 1.9x);
  --packings 0.9x (75%, 100%); --camera 2.1x (92%, 100%; back 2.9x);
  --small-cell 18 ok (14 before), none ok and wrong, none beyond two
  phi_err. Before:)
  (After the disagreement of the beads beside the walls with the edges was
  counted once in phi_err, 4ac7548, and find_cell and the rectifying map made
  faster, c0f441e, the same runs: seeds 11, 0, 23 36 ok each, every other
  figure the same but phi_err's calibration, 1.3x over the 144 (91% within
  one phi_err, 100% within two; front 1.1x, back 1.4x, ring 1.3x);
  --packings 36 ok, 1.0x (79%, 100%); --camera 48 ok, 2.7x; --lens 144 ok,
  2.4x (97%, 100%; front 1.8x, back 3.3x, ring 2.0x); --small-cell 14 ok,
  none beyond two phi_err. Before:)
  seeds 11, 0, 23: 144 of 144 measured (35, 36, 34 ok), none ok and wrong,
    recall = precision = 1 on every photo; without a keystone centroid rms
    <= 0.0038 d and |phi - true phi| <= 1.7e-4; every keystone and
    all-effects photo a warning (the contacts fix the scale along y to
    ~5e-4: up to 0.0067 d and 2.7e-4 on seed 11, 0.0060 d and 6.2e-4 on
    seed 0, 0.019 d and 9.2e-4 on seed 23, within 1.9 phi_err). phi_err's
    calibration: seed 11 3.1x (100% within one phi_err, 100% within two),
    seed 0 2.2x (98%, 100%), seed 23 1.1x (79%, 100%); over the 144 1.6x,
    92%, 100% (front 1.2x, back 1.9x, ring 1.4x); of the 36 keystone photos
    11 beyond one phi_err, none beyond two (18 of 48 and two before).
  --packings: 48 of 48 measured (36 ok), recall = precision = 1 on every
    photo (nine photos 1-3 beads off before: six with a bead the packing
    left touching nothing, one with a crystal's three beads hidden by their
    interstices, one with a top bead cut by the cell's span, one with two
    glare spots over the bed), none ok and wrong; 1.2x, 81% within one
    phi_err, 100% within two; one back-lit photo (sd 1%, 26 px) ok with
    centroid rms 0.0060 d (its beads 0.005 d low on average) and phi 2.2e-4
    off.
  --camera: 48 of 48 measured (47 ok), recall = precision = 1, centroid rms
    <= 0.0038 d and |phi - true phi| <= 1.4e-4 on every photo; 3.7x (back
    light 6.8x).
  --lens --seed 11 0 23 (the lens each photo's EXIF states, commit eafe42e):
    144 of 144 measured (138 ok, 6 back-lit warnings for phi_err > 5e-4),
    none ok and wrong, recall = precision = 1 on every photo; the 36
    keystone and all-effects photos |phi - true phi| <= 2.4e-4 and centroid
    rms <= 0.0046 d but one (all, front, 26 px, seed 23: 0.0060 d, the tilt
    read 2.19 degrees from walls JPEG 60 bent by ~1e-4 rad); the rest as
    above. phi_err 3.3x over the 144 (99% within one, 100% within two;
    front 2.1x, back 5.0x, ring 2.3x).
  --small-cell: 24 of 24 measured (12 ok), none ok and wrong, none off by
    more than two phi_err; one front-lit photo a bead short (a bead the
    packing left hanging on the side of another, 0.2 d lower, taken for
    resting on nothing; a warning by the count).
  Speed (seed 11): plain path 0.050 s/MPix at 26 px per bead and 0.016 at
    48, rig path median 0.056 (1.1x) and 0.024 (1.4x). Against 15dc7cb
    (`python benchmarks/speed_against.py`, three runs of the last code):
    the rig path 1.28x, 1.61x and, over 10 pairs, 1.54x that day's plain
    path (the machine's speed moved by up to 30% within a run: the plain
    paths alone read 0.89-1.14x): at the issue's 1.5x, not clearly within
    it. Against this round's start (`--rev a97aa30 --rig`, three runs)
    1.01x, 1.06x and 1.31x on the rig photos, 0.96-1.22x on the plain.
The runs before (commit a97aa30), with the bead candidates' ring filters by
FFT and the coherence in float32 (commits 7b5041f-7e16d83; outcomes as
before to ~1e-5 in phi):
  seeds 11, 0, 23: 144 of 144 measured (35, 36, 33 ok), none ok and wrong;
    on the 108 photos without a keystone recall = precision = 1 but one
    (seed 23, rotated -1.5 degrees, front light at 26 px: one bead too
    many, a warning by the count), centroid rms <= 0.0038 d, |phi - true
    phi| <= 1.7e-4; every keystone and all-effects photo a warning (the
    contacts fix the scale along y to ~3e-4: up to 0.0066 d and 3.2e-4 on
    seed 11, 0.019 d and 9.4e-4 on seed 23). phi_err's calibration (rms
    phi_err over rms phi error, photos within one and two phi_err): seed 11
    2.8x (100%, 100%), seed 0 2.3x (98%, 100%), seed 23 1.1x (77%, 98%);
    over the 144: 1.6x, 92% within one, 99% within two; front 1.3x, back
    1.9x, ring 1.4x. The back-lit look part (the beads leaning on the
    walls disagree with the edges on the scale; phi_err carries all of
    it) is what keeps back light above the others: over 4 x 48 rig photos
    and 48 of the 12 mm cell that reading correlated with the scale's true
    error by 0.09-0.23 (0.87-0.90 for bright beads), but nothing in a
    photo tells a wall's edge off from the silhouettes beside it.
  Speed (seed 11): plain path 0.072 s/MPix at 26 px per bead and 0.021
    at 48, rig path median 0.081 (1.1x) and 0.032 (1.5x). Timed side by
    side with the code of the day the rig photos were first asked for
    (`python benchmarks/speed_against.py`: 15dc7cb, before the rig path,
    and this checkout in turn, 15 photos at 48 px per bead, each the least
    of 12 runs; twice): its plain path median 0.0233-0.0237 s/MPix, today's
    0.0224-0.0236 (ring light 0.035-0.037 against 0.023-0.024: the hole
    search's later rounds round a patch of dim beads), today's rig path
    median 0.032-0.034: 1.37-1.45x. Before these commits (2e8a51b, the same
    photos): rig path 0.035-0.039, rotated 0.047-0.051.
  --packings: 48 of 48 measured (27 ok), none ok and wrong, ok ones within
    2.7e-4; nine with a bead or two missed or too many (warnings by the
    count or a hole); 1.5x, 83% within one phi_err, 96% within two (two
    keystone photos 2.0 and 2.2 phi_err off).
  --camera: 48 of 48 measured (47 ok), recall = precision = 1, centroid
    rms <= 0.0038 d and |phi - true phi| <= 1.3e-4 on every photo, the
    keystone's too; 3.6x (back light 6.5x: its look part).
The runs before (commit 2e8a51b), with bright beads' scale taken halfway
between the walls' edges and the beads leaning on them, and a back-lit
crystal grown into the bed the frame is read from:
  seed 11: 48 of 48 measured (35 ok, 13 warning), recall = precision = 1 on
    every photo, |phi - true phi| <= 2.8e-4, none ok and wrong; centroid
    rms <= 0.005 d but for one all-effects photo (front, 48 px, 0.0070 d:
    the contacts' stretch sets the heights, a warning); rms phi error
    9.5e-5 against rms phi_err 3.0e-4 (ok 6.9e-5 against 2.4e-4; the
    phi error was 1.3e-4, phi_err 3.3e-4); speed 1.3x at 26 px per bead,
    1.9x at 48 in this run (1.0-1.3x and 1.4-1.9x over this round's
    runs, and the same for 04235c7's code timed beside it on 12 of the
    photos: the figure moves with the machine, not the change).
  seed 0: 48 measured (36 ok), recall = precision = 1, |phi - true phi|
    <= 2.9e-4 but one all-effects back-lit photo (6.0e-4, a warning whose
    phi_err is 5.5e-4), rms <= 0.005 d but that photo (0.0060 d); 1.2e-4
    against 2.8e-4.
  seed 23: 48 measured (33 ok), none ok and wrong, 2.9e-4 against 3.3e-4;
    its twelve keystone photos 3.5-9.1e-4 low (warnings, up to 2.7
    phi_err off: the packing's own contacts skew the foreshortening).
  --camera (seed 11): 48 of 48 measured (46 ok, 2 warning: back light's
    look part of phi_err above 5e-4), recall = precision = 1, centroid rms
    <= 0.0045 d and |phi - true phi| <= 1.3e-4 on every photo; 6.9e-5
    against 2.6e-4 of phi_err.
  --packings: 48 of 48 measured (27 ok, 21 warning), none ok and wrong;
    nine with a bead or two missed or too many (recall 0.997-0.999,
    warnings by the count or a hole, each within its phi_err); two
    keystone photos 2.0 and 2.2 phi_err off (seeds 31 and 51: the
    foreshortening read from their packings' contacts).
  --small-cell (seed 11): 24 of 24 measured (11 ok: the walls' part of the
    scale halved in quadrature for bright beads; none before), none ok and
    wrong (the ok ones within 3.9e-4), none off by more than two phi_err;
    1.9e-4 against 1.4e-3 of phi_err.
The runs before these (commit 04235c7 and earlier):
  seed 11: 48 of 48 measured (34 ok, 14 warning), recall = precision = 1 on
    every photo, |phi - true phi| <= 3.1e-4, none ok and wrong; centroid
    rms <= 0.0045 d but for three all-effects photos (0.0057-0.0064 d,
    warnings: the contacts' stretch, good to ~3.3e-4, a packing's own
    anisotropy, sets the heights); rms phi error 1.2e-4 against rms
    phi_err 3.3e-4 (ok 1.1e-4 against 2.7e-4); speed 1.2x at 26 px per
    bead, 1.6x at 48.
  seed 0: 48 measured (36 ok), recall = precision = 1, |phi - true phi|
    <= 3.2e-4 but one all-effects back-lit photo (6.0e-4, a warning whose
    phi_err is 5.5e-4), rms <= 0.005 d but that photo (0.0060 d); 1.5e-4
    against 3.2e-4 (2.1x); 1.2x and 1.5x.
  --camera (every photo through the renderer's camera as a calibration
    gives it: the keystone's tilt from the walls' convergence and the focal
    length), seed 11: 48 measured (45 ok, 3 warning: phi_err above 5e-4,
    back light's look and the walls' edges), recall = precision = 1,
    centroid rms <= 0.0045 d on every photo, |phi - true phi| <= 2.7e-4;
    1.1e-4 against 3.0e-4; 1.1x and 1.5x.
  phi_err takes each wall's place as good to 0.057 px at best
    (imaging._frame.WALL_EDGE_ERR_PX, the walls' error on these photos);
    on the edge points' scatter alone it was 3.1e-4, 3.0e-4 and 2.8e-4 in
    the three runs above (commit bba0d3a), with 34, 36 and 45 photos ok.
  The faces' edge points beside a bead the bed's candidates missed (a
    column of them leaning on a wall, a bottom corner) lay up to a px
    outward; now such profiles are told by the plate's level beyond the
    edge and left out. Before (commit bba0d3a): seed 11 32 ok, 1.3e-4
    against 3.5e-4; seed 0 35 ok, |phi - true phi| <= 4.2e-4, 1.4e-4
    against 3.4e-4; --camera 42 ok, rms <= 0.00496 d.
  --packings (a packing of its own per photo, seeds 12-59): 46 of 48
    measured (23 ok, 23 warning), none ok and wrong; two errors (the cell
    not found: barrel back-lit and all effects ring-lit at 26 px);
    warnings for beads missed (recall 0.93-0.999), keystone stretches off
    by up to 6e-4 (rms up to 0.019 d) and phi_err above 5e-4; ok 1.4e-4
    against 2.7e-4.
  Before the last round (commit 94cd096, seed 11): 48 measured (36 ok),
    one false positive (precision 0.999), speed 1.7x and 2.2x. The rig
    path's cost at 48 px per bead is in finding the cell: the square path's
    candidates at the outermost edges' scale (whose spacing gives the first
    bead size), the bed's candidates over the whole photo, the bead-size
    search on tiles where the photo has no straight outermost edges
    (rotated 3 degrees), and a second bed search where the first size's bed
    does not line up (back light at 48 px, filtered at 12 px per bead).
  --small-cell (the sample experiment's 12 mm cell, 260 beads at 24 px per
    bead, each photo a packing of its own turned by up to 3 degrees; seeds
    11 and 0): 24 of 24 measured on both, none ok: each photo's phi_err is
    above 5e-4 from the walls alone (their 0.057 px each over 288 px put
    the scale's part at 4.8e-4); recall 1 but for two photos of seed 11
    (one bead missed each, by the count too), precision 1 but for one of
    seed 0 (two beads too many, by the count); none off by more than two
    phi_err; rms phi error 1.4e-4 and 3.3e-4 against rms phi_err 1.4e-3
    and 1.6e-3 (2.1e-4 and 3.5e-4 before the plate's level told the
    profiles across missed beads). Centroid rms up to 0.0067 d: the walls
    misplace the scale of a cell that narrow by ~3e-4 over the bed's
    height. Before the round of commit bba0d3a 5 of seed 11's 8 back-lit
    photos ended in "no cell found" (glints in a wall a bead outside its
    face), one back-lit photo of seed 0 was ok with phi 8.6e-4 off, a
    front-lit one an error (a bead size guessed from the outermost edges
    gave a bed of the gaps) and a ring-lit one (its bottom beads'
    reflections in the floor bar hid the floor).
  --rig --seed 23 (a packing none of the constants was set on): 48 of 48
    measured (34 ok), none ok and wrong, rms phi error 2.8e-4 against
    3.7e-4 of phi_err; but its twelve keystone photos read the
    foreshortening 4-10e-4 too strong (the packing's own contacts read
    -2.6e-4 in their true places), so their heights come out 0.006-0.016 d
    high (rms up to 0.018 d) and phi 2.3-8.5e-4 low, warnings, one 2.2
    phi_err off. Over seeds 30-37 (42 keystone photos) the stretch's
    error is 3.2e-4 rms against 3.2e-4 of its sigma, 1.8e-4 of it the
    detection's own and a mean of +1.8e-4 the packings' (their contacts
    read -1.9e-4 on average over seeds 11-40, true places): none of them
    off by more than two phi_err. Back-lit crystals: the ring filter puts a
    candidate on the interstice between three beads (0.58 d from each, as
    strong as they are) and none on them; their neighbours' fits, pulled
    toward the unexplained beads, fail min_quality in patches of ~20. With
    one hole search that filled one pit per patch, five of those 16
    back-lit photos (seeds 31, 32, 33, 37) lost beads, phi 6e-3 to 6e-2
    low (seed 33, 26 px: 842 of 900 found), and one (seed 32, 26 px) was
    an error. The hole search now takes every ring peak around a hole down
    to 0.45 d apart, those touching two beads found, round after round:
    13 of the 16 have recall and precision 1 (seed 33: 900), seeds 31 and
    37 at 48 px still lose half the bed (a frame misplaced; warnings with a
    phi_err of 0.6-0.75), seed 32 at 26 px is still an error.
  --small-cell --seed 23: 23 of 24 measured, none ok and wrong, none off
    by more than two phi_err; a ring-lit photo (2320) read the packing's
    own -2.0e-3 as a stretch and undid it (rms 0.026 d, phi 1.9e-3 low,
    phi_err 1.2e-3).
  --small-cell --sizes 48 (seed 11): 24 of 24 measured (10 ok), none off
    by more than two phi_err, none ok and wrong, but by a hair: front-lit
    photos at 48 px per bead come out 2.5-4.6e-4 high, their walls ~0.09 px
    too far apart (the edge's centroid rectifies the noise toward the
    brighter wall), more than the walls' 0.057 px floor in phi_err; photo
    1109 is ok with phi 4.6e-4 off (phi_err 4.0e-4), 5.1e-4 at commit
    bba0d3a, where it was ok and wrong.
  The bundled sample experiment, whose photos show the whole rig
    (benchmarks/sample_accuracy.py): see that script.
  Each rig and small-cell table ends with the walls' error over its photos
    square to the camera (the scale found against the true one over the
    cell's width; no keystone): --rig 0.065 px a wall (seed 11) and 0.063
    (seed 0), 36 photos each; --small-cell 0.035 and 0.048 px at 24 px per
    bead, 0.088 and 0.082 at 48 (--sizes 48; seeds 11 and 0, 24 photos
    each). phi_err takes 0.057 px a wall (WALL_EDGE_ERR_PX, set on 14
    photos): below what the walls show at 48 px per bead, where front-lit
    walls come out too far apart. No photo of these sets is ok and wrong.
  Before the walls' line each table gives the rms of each of phi_err's
    parts over its measured photos: --rig (seed 11) look 2.5e-4, scale
    1.5e-4, stretch 1.4e-4, centroids 7.0e-5, window 1.3e-5, against
    1.2e-4 of phi error in all. The look's part (a contraction across
    read from the beads leaning on the walls, which show up to 3x the
    bulk's) reaches 3-5.6e-4 on the back-lit 26 px photos, whose phi is
    0.3-2.1e-4 off; without it phi_err would be 1.7x the error, with no
    photo off by more than two. --small-cell (seed 11): count 9.7e-4
    (one bead in 260 not found), look 8.8e-4, scale 4.8e-4, against
    1.4e-4.
  HoughCircles: rms 0.10 d front at 26 px, 0.02-0.05 d elsewhere, recall
    0.58-0.67 under back light at 26 px and 0.00-0.18 under ring light.

Last run (`OMP_NUM_THREADS=1 python benchmarks/imaging_accuracy.py`, seed 11, 2
shared x86-64 cores, other jobs paused; timings are CPU seconds of one thread,
the least of seven runs of each photo taken a pass over all photos apart):

  tapbed.imaging, every style and size, gap 1.15 d and 1.44 d:
    recall 1.000, precision 1.000, centroid rms 0.00052-0.0026 d
    (0.036-0.12 px), |phi error| <= 1.0e-4;
    0.068-0.084 s/MPix at 26 px per bead (the first two fit rounds on a
    copy binned to 12-13 px per bead, the last at full resolution),
    0.023-0.026 at 48 (last round 2x2 binned), 0.012-0.013 at 88 (3x3);
    the same timing of the code before its last speed-ups (commit 43df4c9,
    same session): 0.093-0.103, 0.031-0.035 and 0.020;
    peak memory of one worker on a 12.2 MPix photo 0.36 GB (0.20 GB of it
    the interpreter and libraries);
    pixel locking: fractional parts uniform (KS p 0.031-0.084, 900 beads),
    residual pixel-phase error within +-0.010 px (0.0004 d).
  cv2.HoughCircles, tuned: front light recall 1.000 but rms 0.019-0.077 d
    and |phi error| 8.5e-5-2.0e-3; back and ring light recall 0.002-1.0,
    rms 0.006-0.16 d, phi off by 2e-4 to 0.87.
Goals: all met then. This round's run (commit 7e16d83, the same command):
  recall and precision 1.000, centroid rms 0.00053-0.00257 d, |phi error|
  <= 1.0e-4 (unchanged); 0.064-0.104 s/MPix at 26 px per bead, 0.019-0.033
  at 48, 0.009-0.010 at 88; peak memory 0.36 GB. The speed goal is missed
  by the ring-lit photo of the 1.44 d gap at 26 px (0.104; 0.120 with the
  code before this round, 2e8a51b, timed beside it): the hole search's
  later rounds, added for back-lit crystals, look closer round its patches
  of dim beads. Ring light at 48 px costs 0.033 against front light's 0.021
  for the same reason. The next round (commit 6e5f043, `--quick`): recall
  and precision 1.000, centroid rms <= 0.00253 d, |phi error| <= 1.0e-4;
  0.053-0.086 s/MPix at 26 px per bead (the 1.44 d ring-lit photo 0.086),
  0.018-0.028 at 48; peak memory 0.36 GB.
The speed of this machine's cores swings by up to 50%
within seconds (the same run timed back to back read up to 0.115 s/MPix at
26 px per bead), hence the spread-out runs. The cost follows the beads,
not the pixels (~1000 beads per MPix at 26 px per bead): per 0.9 MPix
photo ~4 ms for the walls and floor, ~11 ms for the candidates, ~17 ms
for the two coarse fit rounds, ~3 ms for the hole search and ~20 ms for the
last round (each bead's pixels, the mean bead and its anchoring, the
Gauss-Newton fit).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np
from scipy import stats
from scipy.spatial import cKDTree

from imaging import (PhotoError, PhotoSetup, ProcessConfig, fit_run_frame, measurement_window,
                     packing_fraction, process_image, synthetic, synthetic_rig)
from imaging._frame import WALL_EDGE_ERR_PX
from imaging._lens import read_lens

CELL_MM = 28.0
N_BEADS = 900
GOALS = {"rms_d": 0.003, "phi": 2e-4, "s_per_mpix": 0.1, "memory_gb": 1.0}


def make_photo(style, px_per_bead, gap_d, seed):
    # The lab's beads: d = 1.000 +- 0.005 mm; phi is counted with d = 1 mm.
    x, y, z = synthetic.dense_packing(N_BEADS, CELL_MM, gap_mm=gap_d, seed=seed)
    d = np.random.default_rng(seed).uniform(0.995, 1.005, N_BEADS)
    return synthetic.render(x, y, d, CELL_MM, z_mm=z, style=style, px_per_mm=px_per_bead,
                            seed=seed + 1000, nominal_d_mm=1.0)


def score_phi(x_px, y_px, truth):
    # phi of detections in the true cell frame and window-rule (Hough's
    # phi uses this; ours uses its own walls, floor and surface).
    s = truth["px_per_mm"]
    x_mm = (np.asarray(x_px) - truth["cell_left_px"]) / s
    y_mm = (truth["floor_px"] - np.asarray(y_px)) / s
    try:
        window = measurement_window(x_mm, y_mm, 1.0, CELL_MM, 4.0)
    except ValueError:
        return float("nan")
    return packing_fraction(x_mm, y_mm, 1.0, window)


def hough(image, truth, method, canny, votes):
    grey8 = image if image.dtype == np.uint8 else (image // 257).astype(np.uint8)
    d_px = truth["px_per_mm"]
    blurred = cv2.GaussianBlur(grey8, (0, 0), max(1.0, 0.03 * d_px))
    circles = cv2.HoughCircles(blurred, method, dp=1, minDist=0.8 * d_px, param1=canny,
                               param2=votes, minRadius=int(0.45 * d_px),
                               maxRadius=int(np.ceil(0.55 * d_px)))
    if circles is None:
        return np.empty(0), np.empty(0)
    x, y = circles[0, :, 0].astype(float), circles[0, :, 1].astype(float)
    # Keep centres inside the cell, as ours are.
    keep = ((x > truth["cell_left_px"]) & (x < truth["cell_right_px"])
            & (y < truth["floor_px"]))
    return x[keep], y[keep]


HOUGH_GRID = ([(cv2.HOUGH_GRADIENT, canny, votes) for canny in (60, 120)
               for votes in (10, 15, 20, 30)]
              + [(cv2.HOUGH_GRADIENT_ALT, canny, votes) for canny in (150, 300)
                 for votes in (0.5, 0.7, 0.85)])
METHOD_NAMES = {cv2.HOUGH_GRADIENT: "GRADIENT", cv2.HOUGH_GRADIENT_ALT: "GRADIENT_ALT"}


def tune_hough(image, truth):
    best, best_key = None, None
    for params in HOUGH_GRID:
        sc = synthetic.score_detection(*hough(image, truth, *params), truth)
        r, p = sc["recall"], sc["precision"]
        f1 = 2 * r * p / (r + p) if r + p > 0 else 0.0
        key = (round(f1, 4), -sc["rms_px"] if np.isfinite(sc["rms_px"]) else -1e9)
        if best_key is None or key > best_key:
            best, best_key = params, key
    return best


def cpu_seconds(f, *args):
    # CPU time of this process (one thread) for one call: a fair "one core"
    # figure on a shared machine, where other work only ever adds to it.
    start = time.process_time()
    out = f(*args)
    return out, time.process_time() - start


def measure(style, px_per_bead, gap_d, seed):
    # Scores of both detectors on one photo; the timings come later
    # (`time_rows`).
    image, truth = make_photo(style, px_per_bead, gap_d, seed)
    config = ProcessConfig(cell_width_mm=CELL_MM)
    result = process_image(image, config)
    ours = synthetic.score_detection(result.x_px, result.y_px, truth)
    ours.update(phi_err=result.phi - truth["phi"])
    tune_image, tune_truth = make_photo(style, px_per_bead, gap_d, seed + 50)
    params = tune_hough(tune_image, tune_truth)
    hx, hy = hough(image, truth, *params)
    theirs = synthetic.score_detection(hx, hy, truth)
    theirs.update(phi_err=score_phi(hx, hy, truth) - truth["phi"],
                  params=f"{METHOD_NAMES[params[0]]} {params[1]}/{params[2]}")
    return {"style": style, "px": px_per_bead, "gap": gap_d, "mpix": image.size / 1e6,
            "ours": ours, "hough": theirs, "image": image, "truth": truth,
            "hough_args": params}


def time_rows(rows, passes=7):
    # Seconds per megapixel of both detectors on every photo, the least of
    # `passes` runs, the runs of one photo a pass over all photos apart
    # (~3 s) rather than back to back: the speed of this shared machine's
    # cores swings by up to 50% from one second to the next (a fixed Python
    # loop takes 0.20-0.30 s of CPU time within a few seconds), and the
    # least of runs spread out is the code's own speed.
    config = ProcessConfig(cell_width_mm=CELL_MM)
    for row in rows:
        row["ours"]["s_per_mpix"] = row["hough"]["s_per_mpix"] = np.inf
    for _ in range(passes):
        for row in rows:
            _, ours_s = cpu_seconds(process_image, row["image"], config)
            _, hough_s = cpu_seconds(hough, row["image"], row["truth"], *row["hough_args"])
            for key, seconds in (("ours", ours_s), ("hough", hough_s)):
                row[key]["s_per_mpix"] = min(row[key]["s_per_mpix"], seconds / row["mpix"])


def locking(style, seed):
    # Fractional parts of the centroids of a fully random packing (no lattice,
    # whose rows share subpixel phases) must be uniform on [0, 1); also the
    # mean error in five bins of the true fractional part (locking pulls
    # centres toward pixel centres: errors of opposite sign either side of
    # 0.5).
    x, y, z = synthetic.dense_packing(N_BEADS, CELL_MM, crystal_fraction=0.0, seed=seed)
    d = np.random.default_rng(seed).uniform(0.995, 1.005, N_BEADS)
    image, truth = synthetic.render(x, y, d, CELL_MM, z_mm=z, style=style, px_per_mm=26.0,
                                    seed=seed + 1, nominal_d_mm=1.0)
    result = process_image(image, ProcessConfig(cell_width_mm=CELL_MM))
    p = min(stats.kstest(np.mod(result.x_px, 1), "uniform").pvalue,
            stats.kstest(np.mod(result.y_px, 1), "uniform").pvalue)
    tx, ty = np.array(truth["x_px"]), np.array(truth["y_px"])
    _, j = cKDTree(np.column_stack([result.x_px, result.y_px])).query(np.column_stack([tx, ty]))
    err = result.x_px[j] - tx
    phase = np.minimum((np.mod(tx, 1) * 5).astype(int), 4)
    by_phase = [float(err[phase == k].mean() - err.mean()) for k in range(5)]
    return p, by_phase


def memory_12mpix():
    # One worker's peak resident memory processing a 12 MPix photo from disk,
    # in a fresh process (Python, numpy, OpenCV and numba included; Linux).
    # Run
    # twice: a first run may compile numba kernels whose cache a source edit
    # invalidated (compiling takes ~0.7 GB that a worker never needs again).
    with tempfile.TemporaryDirectory() as tmp:
        image, _ = make_photo("front", 95.0, 1.15, 3)
        path = Path(tmp) / "big.png"
        cv2.imwrite(str(path), image)
        # VmHWM (peak resident set of this process image), not ru_maxrss:
        # Linux carries ru_maxrss over an exec from the forking parent.
        code = (
            "import json, re\n"
            "def hwm():\n"
            "    text = open('/proc/self/status').read()\n"
            "    return int(re.search(r'VmHWM:\\s+(\\d+)', text).group(1))\n"
            "import imaging\n"
            "base = hwm()\n"
            f"r = imaging.process_photo({str(path)!r}, imaging.ProcessConfig(cell_width_mm=28.0))\n"
            "print(json.dumps({'status': r.status, 'n': r.n_beads, 'base_kb': base,"
            " 'rss_kb': hwm()}))\n")
        env = dict(os.environ, OMP_NUM_THREADS="1")
        for _ in range(2):
            out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                                 env=env, check=True)
        info = json.loads(out.stdout.strip().splitlines()[-1])
        return image.size / 1e6, info["rss_kb"] / 1024 ** 2, info


def fmt(v, spec):
    return "nan" if v is None or not np.isfinite(v) else format(v, spec)


# The effects a rig adds, one at a time and all together (issue 14's set):
# the whole cell is in view in every photo (walls with their outer faces,
# frame, clamps, table, glare lines and specks).
RIG_EFFECTS = {
    "rig": {},
    "rot 3": {"rotation_deg": 3.0},
    "rot -1.5": {"rotation_deg": -1.5},
    "key 2": {"keystone_deg": 2.0},
    "barrel": {"k1": -0.02},
    "jpeg 60": {"jpeg_quality": 60},
    "sd 1%": {"d_sd": 0.01},
    "all": {"rotation_deg": 3.0, "keystone_deg": 2.0, "k1": -0.02, "jpeg_quality": 60,
            "d_sd": 0.01},
}


def make_rig_photo(style, px_per_bead, effects, seed, tap=0, view_top_mm=None):
    # The paper's cell: 28 mm, 900 beads of d = 1 mm (sd 0.1% unless the
    # effect spreads them), drawn by the second renderer. Tap k > 0 of a
    # run: the same rig (lamp, looks, specks, glare, the camera's pose and
    # the photo's size: tap 0's view, `view_top_mm` from its truth) over
    # another packing, with noise of its own; tap 0 is the photo itself.
    effects = dict(effects)
    d_sd = effects.pop("d_sd", 0.001)
    packing_seed = seed + 100 * tap
    if tap:
        effects.update(view_top_mm=view_top_mm, noise_seed=seed + 5000 + tap)
    x, y, z = synthetic.dense_packing(N_BEADS, CELL_MM, seed=packing_seed)
    d = 1.0 + d_sd * np.random.default_rng(packing_seed).standard_normal(N_BEADS)
    return synthetic_rig.render_rig(x, y, d, z, cell_width_mm=CELL_MM, style=style,
                                    px_per_mm=px_per_bead, seed=seed + 1000, **effects)


def rig_run_frame(style, px_per_bead, effects, seed, image, truth, n_photos, camera, lens):
    # The frame of a run of `n_photos` taps by this photo's rig, it the
    # first (`make_rig_photo`), fitted as tapbed process fits it
    # (`imaging.fit_run_frame`): from the photos as files, PNG with the
    # EXIF lens where `lens`, else plain (no lens to read).
    config = ProcessConfig(cell_width_mm=CELL_MM, bead_count=N_BEADS,
                           setup=rig_setup(image, truth, camera, False))
    with tempfile.TemporaryDirectory() as tmp:
        paths = []
        for tap in range(n_photos):
            tap_image, tap_truth = ((image, truth) if tap == 0 else
                                    make_rig_photo(style, px_per_bead, effects, seed, tap,
                                                   truth["view_top_mm"]))
            path = Path(tmp) / f"tap_{tap:03d}.png"
            if lens:
                synthetic.write_photo(path, tap_image, tap_truth)
            else:
                cv2.imwrite(str(path), tap_image)
            paths.append(path)
        frame, problems = fit_run_frame(paths, config, photos=n_photos)
    return frame, problems


def rig_hough(image, truth, params):
    # HoughCircles over the whole photo, its centres mapped to the cell by
    # the true camera and kept inside the cell, its phi in the true window.
    whole = dict(truth, cell_left_px=-np.inf, cell_right_px=np.inf, floor_px=np.inf)
    hx, hy = hough(image, whole, *params)
    x_mm, y_mm = synthetic_rig.photo_to_cell(truth, hx, hy)
    inside = (x_mm > 0) & (x_mm < CELL_MM) & (y_mm > 0)
    return hx[inside], hy[inside], x_mm[inside], y_mm[inside]


SPEED_PASSES = 3


def width_error_px(result, truth, width_mm):
    # How much further apart than the true faces the walls were found, [px]:
    # the scale's error over the cell's width (a photo square to the camera,
    # whose scale is one number).
    return (result.px_per_mm / truth["px_per_mm"] - 1.0) * width_mm * truth["px_per_mm"]


def rms(values):
    return float(np.sqrt(np.mean(np.square(values))))


def print_walls(width_err_px):
    # The walls' error over the photos square to the camera, against the one
    # phi_err takes for each wall (imaging._frame.WALL_EDGE_ERR_PX).
    w = np.array([v for v in width_err_px if np.isfinite(v)])
    if w.size:
        print(f"walls found {np.mean(w):+.3f} px further apart than the true faces on average "
              f"over the {w.size} photos square to the camera, rms {rms(w):.3f} px: "
              f"{rms(w) / np.sqrt(2):.3f} px a wall, where phi_err takes {WALL_EDGE_ERR_PX} px")


def print_calibration(measured):
    # How phi_err's one sigma holds over the measured photos, per light and
    # in all: the rms phi error against the rms phi_err (a calibrated sigma
    # gives 1), and the share of photos within one and two phi_err of the
    # truth (68% and 95% for a normal error).
    groups = [(style, [r for r in measured if r["style"] == style])
              for style in synthetic_rig.RIG_STYLES] + [("all", measured)]
    cells = []
    for name, part in groups:
        if part:
            err = np.array([r["ours"]["phi_err"] for r in part])
            sigma = np.array([r["ours"]["phi_sigma"] for r in part])
            z = np.abs(err) / sigma
            cells.append(f"{name} {rms(sigma) / rms(err):.1f}x, {np.mean(z < 1):.0%} within "
                         f"one, {np.mean(z < 2):.0%} two")
    print("rms phi_err over rms phi error (within one and two phi_err): " + "; ".join(cells))


def print_parts(parts):
    # Which of phi_err's parts (imaging._pipeline.phi_uncertainty) make it,
    # as rms over the photos (0 where a part does not apply).
    names = sorted({name for p in parts for name in p})
    if names:
        print("phi_err's parts, rms over the measured photos: " + ", ".join(
            f"{name} {rms([p.get(name, 0.0) for p in parts]):.1e}"
            for name in names))


def rig_setup(image, truth, camera=False, lens=False):
    # What the lab tells imaging about the photo's camera: nothing, its
    # calibration (`camera`: synthetic_rig.camera_model), or (`lens`) the
    # lens the photo's EXIF states, read back from the photo written as a
    # PNG (synthetic_rig.stated_lens: the focal length to whole mm; the
    # lens's bow still fitted to the walls).
    if camera:
        return PhotoSetup(camera=synthetic_rig.camera_model(truth))
    if not lens:
        return None
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "photo.png"
        synthetic.write_photo(path, image, truth)
        return PhotoSetup(lens=read_lens(path, image.shape))


def rig_table(sizes, seed, styles=None, effects=None, packings=False, camera=False,
              timed=True, lens=False, run=0):
    # One row per style, size and effect: tapbed.imaging and HoughCircles
    # (tuned on a clean rig photo of another seed) scored in the cell's
    # frame; phi in the true window. With `packings`, every photo shows a
    # packing of its own (seed + 1, + 2, ...), as a run's taps do: the set
    # then samples what varies from packing to packing (the contacts'
    # anisotropy a keystone's stretch is read from), which one packing
    # shared by all photos cannot, at the cost of comparing the effects on
    # different beds. With `camera`, every photo is processed with the
    # renderer's camera as a lab's calibration gives it (focal length and
    # lens: synthetic_rig.camera_model); with `lens`, with the lens its
    # EXIF states (`rig_setup`). With `run` > 1, every photo is measured in
    # the frame of a run of that many taps by its rig (`rig_run_frame`).
    # Without `timed`, no speed passes.
    # The lab knows how many beads it poured (run.toml beads.count).
    config = ProcessConfig(cell_width_mm=CELL_MM, bead_count=N_BEADS)
    head = (f"{'effect':8} {'style':5} {'px/d':>4} {'MPix':>4} | {'status':7} {'recall':>6} "
            f"{'prec':>6} {'rms d':>7} {'bias x':>7} {'bias y':>7} {'phi err':>8} "
            f"{'phi_err':>7} {'s/MPix':>6} | {'recall':>6} "
            f"{'prec':>6} {'rms d':>7} {'phi err':>8}  what tapbed said")
    print("rig photos (imaging.synthetic_rig; cell coordinates)  |"
          "                tapbed.imaging                   |"
          "        cv2.HoughCircles (tuned)")
    print(head)
    print("-" * len(head))
    rows = []
    for style in styles or synthetic_rig.RIG_STYLES:
        for px in sizes:
            tune_image, tune_truth = make_rig_photo(style, px, {}, seed + 50)
            whole = dict(tune_truth, cell_left_px=-np.inf, cell_right_px=np.inf,
                         floor_px=np.inf)
            params = tune_hough(tune_image, whole)
            for name in effects or RIG_EFFECTS:
                photo_seed = seed + 1 + len(rows) if packings else seed
                image, truth = make_rig_photo(style, px, RIG_EFFECTS[name], photo_seed)
                photo_config = replace(config, setup=rig_setup(image, truth, camera, lens))
                if run > 1:
                    frame, problems = rig_run_frame(style, px, RIG_EFFECTS[name], photo_seed,
                                                    image, truth, run, camera, lens)
                    if frame is None:
                        print(f"  no run frame: {'; '.join(problems)[:200]}")
                    else:
                        photo_config = replace(photo_config, setup=replace(
                            photo_config.setup or PhotoSetup(), run_frame=frame))
                start = time.process_time()
                try:
                    result = process_image(image, photo_config)
                    status, message = result.status, result.error
                    ours = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
                    ours["phi_err"] = result.phi - truth["phi"]
                    ours["phi_sigma"] = result.phi_err
                    ours["phi_err_parts"] = result.diagnostics.get("phi_err_parts", {})
                    ours["width_err_px"] = (width_error_px(result, truth, CELL_MM)
                                            if truth["keystone_deg"] == 0 else float("nan"))
                except PhotoError as err:
                    status, message = "error", str(err)
                    ours = {"recall": 0.0, "precision": float("nan"), "rms_d": float("nan"),
                            "phi_err": float("nan"), "phi_sigma": float("nan"),
                            "width_err_px": float("nan"),
                            "bias_d": [float("nan")] * 2}
                seconds = time.process_time() - start
                _, _, hx_mm, hy_mm = rig_hough(image, truth, params)
                theirs = synthetic_rig.score_rig(hx_mm, hy_mm, truth)
                try:
                    window = measurement_window(hx_mm, hy_mm, 1.0, CELL_MM, 4.0)
                    theirs["phi_err"] = packing_fraction(hx_mm, hy_mm, 1.0, window) - truth["phi"]
                except ValueError:
                    theirs["phi_err"] = float("nan")
                o, h = ours, theirs
                print(f"{name:8} {style:5} {px:4.0f} {image.size / 1e6:4.1f} | {status:7} "
                      f"{o['recall']:6.3f} {fmt(o['precision'], '6.3f')} "
                      f"{fmt(o['rms_d'], '7.5f')} {fmt(o['bias_d'][0], '+7.4f')} "
                      f"{fmt(o['bias_d'][1], '+7.4f')} {fmt(o['phi_err'], '+8.1e')} "
                      f"{fmt(o['phi_sigma'], '7.1e')} "
                      f"{seconds / (image.size / 1e6):6.3f} | {h['recall']:6.3f} "
                      f"{fmt(h['precision'], '6.3f')} {fmt(h['rms_d'], '7.5f')} "
                      f"{fmt(h['phi_err'], '+8.1e')}  {message[:90]}", flush=True)
                rows.append({"effect": name, "style": style, "px": px, "status": status,
                             "ours": o, "s_per_mpix": seconds / (image.size / 1e6),
                             "image": image, "config": photo_config})
    measured = [r for r in rows if r["status"] != "error"]
    print()
    print(f"{len(measured)} of {len(rows)} photos measured ("
          f"{sum(r['status'] == 'ok' for r in rows)} ok, "
          f"{sum(r['status'] == 'warning' for r in rows)} warning); goals: recall = precision "
          "= 1, rms <= 0.005 d, |phi err| <= 5e-4")
    wrong_ok = [r for r in rows if r["status"] == "ok" and abs(r["ours"]["phi_err"]) > 5e-4]
    print(f"ok but |phi - true phi| > 5e-4: {len(wrong_ok)} "
          + " ".join(f"({r['effect']} {r['style']} {r['px']:.0f})" for r in wrong_ok))
    if measured:
        print(f"rms |phi - true phi| {rms([r['ours']['phi_err'] for r in measured]):.1e} against "
              f"rms phi_err {rms([r['ours']['phi_sigma'] for r in measured]):.1e} over the "
              "measured photos")
        for status in ("ok", "warning"):
            part = [r for r in measured if r["status"] == status]
            if part:
                print(f"  {status}: rms |phi - true phi| "
                      f"{rms([r['ours']['phi_err'] for r in part]):.1e}, rms phi_err "
                      f"{rms([r['ours']['phi_sigma'] for r in part]):.1e}")
        print_calibration(measured)
        print_parts([r["ours"]["phi_err_parts"] for r in measured])
        print_walls([r["ours"]["width_err_px"] for r in measured])
    if not timed:
        return rows
    # Speed, both paths timed alike in the same run: every rig photo and a
    # photo of `imaging.synthetic` (cropped to the cell) of each size, the
    # least of SPEED_PASSES runs, the runs of one photo a pass over all apart
    # (the column above is each rig photo's first run).
    plain = [{"px": px, "image": make_photo("front", px, 1.15, seed)[0], "config": config}
             for px in sizes]
    timed = [r for r in rows if r["status"] != "error"] + plain
    for r in timed:
        r["best"] = np.inf
    for _ in range(SPEED_PASSES):
        for r in timed:
            r["best"] = min(r["best"], cpu_seconds(process_image, r["image"], r["config"])[1]
                            / (r["image"].size / 1e6))
    for p in plain:
        rig = [r["best"] for r in rows if r["px"] == p["px"] and r["status"] != "error"]
        print(f"{p['px']:.0f} px per bead, least of {SPEED_PASSES} runs: plain path "
              f"{p['best']:.3f} s/MPix, rig path median {np.median(rig):.3f} s/MPix "
              f"({np.median(rig) / p['best']:.2f}x; {min(rig):.3f}-{max(rig):.3f})")
    return rows


# The bundled sample experiment's cell size, as a rig photographs it: a
# 12 mm cell (window margin 2 mm), 260 beads (24 px per bead unless told),
# each photo a packing of its own turned by up to 3 degrees either way.
SMALL_CELL_MM, SMALL_N_BEADS = 12.0, 260


def small_cell_table(seed, px_per_bead=24.0, n_photos=8, styles=None):
    # One row per photo: status, recall, precision, rms, phi - true phi
    # and phi_err; then how many were measured, ok and wrong, and outside
    # two phi_err.
    config = ProcessConfig(cell_width_mm=SMALL_CELL_MM, margin_mm=2.0, bead_count=SMALL_N_BEADS)
    rng = np.random.default_rng(seed)
    head = (f"{'style':5} {'seed':>5} {'rot':>5} | {'status':7} {'recall':>6} {'prec':>6} "
            f"{'rms d':>7} {'phi err':>8} {'phi_err':>7}  what tapbed said")
    print(f"small cell ({SMALL_CELL_MM:g} mm, {SMALL_N_BEADS} beads, {px_per_bead:g} px per bead, "
          "imaging.synthetic_rig; cell coordinates)")
    print(head)
    print("-" * len(head))
    rows = []
    for k in range(n_photos * len(synthetic_rig.RIG_STYLES)):
        style = synthetic_rig.RIG_STYLES[k % len(synthetic_rig.RIG_STYLES)]
        rotation = float(rng.uniform(-3.0, 3.0))
        if styles and style not in styles:
            continue
        photo_seed = 100 * seed + k
        x, y, z = synthetic.dense_packing(SMALL_N_BEADS, SMALL_CELL_MM, seed=photo_seed)
        image, truth = synthetic_rig.render_rig(x, y, 1.0, z, cell_width_mm=SMALL_CELL_MM,
                                                style=style, px_per_mm=px_per_bead,
                                                rotation_deg=rotation, seed=photo_seed + 7,
                                                margin_mm=2.0)
        try:
            result = process_image(image, config)
            status, message = result.status, result.error
            score = synthetic_rig.score_rig(result.x_mm, result.y_mm, truth)
            err, sigma = result.phi - truth["phi"], result.phi_err
            width = width_error_px(result, truth, SMALL_CELL_MM)
            parts = result.diagnostics.get("phi_err_parts", {})
        except PhotoError as error:
            status, message = "error", str(error)
            score = {"recall": 0.0, "precision": float("nan"), "rms_d": float("nan")}
            err = sigma = width = float("nan")
            parts = {}
        rows.append({"status": status, "err": err, "sigma": sigma, "width": width,
                     "parts": parts})
        print(f"{style:5} {photo_seed:5d} {rotation:+5.1f} | {status:7} {score['recall']:6.3f} "
              f"{fmt(score['precision'], '6.3f')} {fmt(score['rms_d'], '7.5f')} "
              f"{fmt(err, '+8.1e')} {fmt(sigma, '7.1e')}  {message[:90]}", flush=True)
    measured = [r for r in rows if r["status"] != "error"]
    print()
    print(f"{len(measured)} of {len(rows)} photos measured "
          f"({sum(r['status'] == 'ok' for r in rows)} ok); ok but |phi - true phi| > 5e-4: "
          f"{sum(r['status'] == 'ok' and abs(r['err']) > 5e-4 for r in rows)}; "
          f"|phi - true phi| > 2 phi_err: {sum(abs(r['err']) > 2 * r['sigma'] for r in measured)}")
    if measured:
        print(f"rms |phi - true phi| {rms([r['err'] for r in measured]):.1e} against rms "
              f"phi_err {rms([r['sigma'] for r in measured]):.1e} over the measured photos")
        print_parts([r["parts"] for r in measured])
        print_walls([r["width"] for r in measured])


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="26 and 48 px per bead only")
    parser.add_argument("--seed", type=int, nargs="+", default=[11],
                        help="packing and noise seed; with --rig several: a table each (speed "
                             "timed on the first) and the phi_err calibration over all")
    parser.add_argument("--no-memory", action="store_true", help="skip the 12 MPix memory run")
    parser.add_argument("--rig", action="store_true",
                        help="only the rig photos' table (imaging.synthetic_rig, 26 and 48 px)")
    parser.add_argument("--styles", nargs="+", choices=synthetic_rig.RIG_STYLES,
                        help="with --rig: only these lighting styles")
    parser.add_argument("--effects", nargs="+", choices=list(RIG_EFFECTS),
                        help="with --rig: only these effects")
    parser.add_argument("--sizes", nargs="+", type=float,
                        help="with --rig: px per bead (default 26 48); with --small-cell: the "
                             "first (default 24)")
    parser.add_argument("--packings", action="store_true",
                        help="with --rig: a packing of its own for every photo")
    parser.add_argument("--camera", action="store_true",
                        help="with --rig: every photo through the renderer's camera model "
                             "(a lab's calibration: focal length and lens)")
    parser.add_argument("--lens", action="store_true",
                        help="with --rig: every photo with the lens its EXIF states (focal "
                             "length and pixel pitch; no calibration)")
    parser.add_argument("--run", type=int, default=0, metavar="N",
                        help="with --rig: every photo measured in the frame of a run of N taps "
                             "by its rig (imaging.fit_run_frame; the rig's other photos show "
                             "other packings with noise of their own)")
    parser.add_argument("--small-cell", action="store_true",
                        help="only the small cell's table (the sample experiment's 12 mm cell "
                             "as a rig takes it: 8 photos a lighting style)")
    args = parser.parse_args(argv)
    cv2.setNumThreads(1)
    if args.small_cell:
        small_cell_table(args.seed[0], (args.sizes or [24.0])[0], styles=args.styles)
        return
    if args.rig:
        pooled = []
        for k, seed in enumerate(args.seed):
            if k:
                print(f"\n--- seed {seed}")
            rows = rig_table(tuple(args.sizes or (26.0, 48.0)), seed, args.styles, args.effects,
                             args.packings, args.camera, timed=k == 0, lens=args.lens,
                             run=args.run)
            pooled += [r for r in rows if r["status"] != "error"]
        if len(args.seed) > 1 and pooled:
            print(f"\nover the {len(pooled)} photos measured of seeds "
                  + " ".join(str(v) for v in args.seed) + ":")
            print_calibration(pooled)
        return
    sizes = (26.0, 48.0) if args.quick else (26.0, 48.0, 88.0)
    cases = [(style, px, 1.15) for px in sizes for style in synthetic.STYLES]
    cases += [(style, 26.0, 1.44) for style in synthetic.STYLES]
    # Compile the numba kernels outside the timings.
    warm_x, warm_y, warm_z = synthetic.dense_packing(120, 10.0, seed=1)
    warm, _ = synthetic.render(warm_x, warm_y, 1.0, 10.0, z_mm=warm_z, px_per_mm=26.0)
    process_image(warm, ProcessConfig(cell_width_mm=10.0, margin_mm=2.0))

    head = (f"{'style':5} {'px/d':>4} {'gap':>4} {'MPix':>5} | {'recall':>6} {'prec':>6} "
            f"{'rms px':>7} {'rms d':>7} {'phi err':>8} {'s/MPix':>6} | {'recall':>6} "
            f"{'prec':>6} {'rms px':>7} {'rms d':>7} {'phi err':>8} {'s/MPix':>6}  hough params")
    print("                          |                    tapbed.imaging"
          "                   |                 cv2.HoughCircles (tuned)")
    print(head)
    print("-" * len(head))
    rows = []
    for k, (style, px, gap) in enumerate(cases):
        print(f"scoring photo {k + 1} of {len(cases)} ...", end="\r", file=sys.stderr, flush=True)
        rows.append(measure(style, px, gap, args.seed[0]))
    print("timing ...", " " * 20, end="\r", file=sys.stderr, flush=True)
    time_rows(rows)
    for row in rows:
        style, px, gap = row["style"], row["px"], row["gap"]
        o, h = row["ours"], row["hough"]
        print(f"{style:5} {px:4.0f} {gap:4.2f} {row['mpix']:5.1f} | "
              f"{o['recall']:6.3f} {o['precision']:6.3f} {fmt(o['rms_px'], '7.4f')} "
              f"{fmt(o['rms_d'], '7.5f')} {fmt(o['phi_err'], '+8.1e')} {o['s_per_mpix']:6.3f} | "
              f"{h['recall']:6.3f} {h['precision']:6.3f} {fmt(h['rms_px'], '7.4f')} "
              f"{fmt(h['rms_d'], '7.5f')} {fmt(h['phi_err'], '+8.1e')} {h['s_per_mpix']:6.3f}  "
              f"{h['params']}", flush=True)
    ours = [r["ours"] for r in rows]
    print()
    print(f"goals: recall = precision = 1, rms <= {GOALS['rms_d']} d, |phi err| <= "
          f"{GOALS['phi']}, <= {GOALS['s_per_mpix']} s/MPix, < {GOALS['memory_gb']} GB "
          "per worker at 12 MPix")
    print(f"tapbed.imaging worst: recall {min(o['recall'] for o in ours):.3f}, precision "
          f"{min(o['precision'] for o in ours):.3f}, rms {max(o['rms_d'] for o in ours):.5f} d, "
          f"|phi err| {max(abs(o['phi_err']) for o in ours):.1e}, "
          f"{max(o['s_per_mpix'] for o in ours):.3f} s/MPix (CPU time, one thread)")
    for style in synthetic.STYLES:
        p, by_phase = locking(style, args.seed[0] + 7)
        print(f"pixel locking, {style:5} at 26 px/d, random packing: KS p of fractional parts "
              f"{p:.3f}; x error by true phase (0-0.2 ... 0.8-1) minus mean: "
              + " ".join(f"{v:+.4f}" for v in by_phase) + " px")
    if not args.no_memory:
        mpix, gb, info = memory_12mpix()
        print(f"peak memory of one worker on a {mpix:.1f} MPix photo: {gb:.2f} GB, of which "
              f"{info['base_kb'] / 1024 ** 2:.2f} GB is the interpreter and libraries "
              f"(status {info['status']}, {info['n']} beads)")


if __name__ == "__main__":
    main()
