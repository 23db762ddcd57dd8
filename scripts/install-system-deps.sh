#!/usr/bin/env bash
# Debian packages robopaint_studio needs beyond Python wheels:
#   Mesa EGL/GL for headless MuJoCo rendering (MUJOCO_GL=egl);
#   Chromium (+ a font) for the headless-browser GUI tests (tests/browser.py): playwright drives
#   /usr/bin/chromium, so nothing downloads a browser build at run time; a CJK font (WenQuanYi Micro Hei),
#   since real task names are Chinese and would show as boxes without one.
# Installs only what is missing; a machine that has them all is left untouched.
set -euo pipefail
packages=(libegl1 libgl1 libegl-mesa0 libgl1-mesa-dri libgles2 chromium fonts-liberation fonts-wqy-microhei)
missing=()
for p in "${packages[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -eq 0 ]; then exit 0; fi
SUDO=""; [ "$(id -u)" -eq 0 ] || SUDO="sudo"
export DEBIAN_FRONTEND=noninteractive
$SUDO apt-get update -qq
$SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
