#!/usr/bin/env bash
# The main job, the way a user runs it: set up blendcore (scripts/setup.sh), then transfer the
# sample rig (data/sample/reference: the ICT-FaceKit face region, 5 blendshapes) onto a real
# MakeHuman head (data/realheads, CC0) and onto a head of its own topology
# (data/sample/new_head.obj: another face, remeshed) with `blendcore transfer`, which fits the
# correspondence itself. Writes to out/demo/ (BLENDCORE_DEMO_OUT overrides):
#   makehuman_head.obj, makehuman_head_rig.glb, makehuman_head_corr.npz,
#   makehuman_head_preview.png, makehuman_head_fit.png   the same for MakeHuman's head
#   new_head_rig.glb      the new rig: the head's neutral and its 5 morph targets
#   new_head_corr.npz     the correspondence, reusable with --correspondence
#   new_head_preview.png  the new rig's shapes
#   new_head_fit.png      the fitted reference over the head, coloured by residual
#   new_head_animated.glb the new rig animated by an iPhone-style take (Live Link Face CSV of
#                         ARKit curves: blinks, a jaw opening, a smile; data/sample/motion)
#   new_head_animation.png a contact sheet of that animation's frames
# Extra arguments go to `blendcore transfer` (e.g. --method structure-aware).
# BLENDCORE_DEMO_NO_SETUP=1 skips the set-up and uses the blendcore on PATH (the tests do).
set -euo pipefail
cd "$(dirname "$0")/.."
if [ "${BLENDCORE_DEMO_NO_SETUP:-0}" != 1 ]; then
  scripts/setup.sh
  # shellcheck disable=SC1091
  . .venv/bin/activate
fi
out="${BLENDCORE_DEMO_OUT:-out/demo}"
head=data/sample/new_head.obj
mkdir -p "$out"
# A real head of other origin first: MakeHuman's (CC0; skull, ears and neck, decimetres, no eye
# or mouth holes), written from the committed base mesh (data/realheads). The fit finds its face
# and its unit by itself; no landmarks, no options.
python data/realheads/realheads.py mh-head "$out/makehuman_head.obj"
blendcore transfer data/sample/reference "$out/makehuman_head.obj" -o "$out/makehuman_head_rig.glb" \
  --save-correspondence "$out/makehuman_head_corr.npz" "$@"
blendcore preview "$out/makehuman_head_rig.glb" -o "$out/makehuman_head_preview.png"
blendcore preview "$out/makehuman_head.obj" --correspondence "$out/makehuman_head_corr.npz" \
  -o "$out/makehuman_head_fit.png"
# A whole character: MakeHuman's head with its eyes, teeth, tongue and lashes as parts (one glb,
# a mesh per part), rigged in one step with the reference shipped in blendcore (`ict`: the 53
# ARKit shapes); every part follows the face, one weight drives them all.
python data/realheads/characters.py mh-head-parts "$out/makehuman_character.glb"
blendcore parts "$out/makehuman_character.glb"
blendcore transfer ict "$out/makehuman_character.glb" -o "$out/makehuman_character_rig.glb"
# Then an ICT identity remeshed to a topology of its own, which the demo also animates.
blendcore transfer data/sample/reference "$head" -o "$out/new_head_rig.glb" \
  --save-correspondence "$out/new_head_corr.npz" "$@"
blendcore preview "$out/new_head_rig.glb" -o "$out/new_head_preview.png"
blendcore preview "$head" --correspondence "$out/new_head_corr.npz" -o "$out/new_head_fit.png"
blendcore animate "$out/new_head_rig.glb" --weights data/sample/motion/live_link_face.csv \
  -o "$out/new_head_animated.glb" --preview "$out/new_head_animation.png"
echo "demo: open $out/makehuman_head_rig.glb, $out/makehuman_character_rig.glb and $out/new_head_rig.glb in Blender (File > Import > glTF) or any glTF viewer; shape keys are the morph targets"
echo "demo: $out/new_head_animated.glb plays the take (60 fps: set the scene's frame rate to 60 before importing into Blender)"
