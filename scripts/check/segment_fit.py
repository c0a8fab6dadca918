#!/usr/bin/env python3
"""The fit from segmented camera images beside the fit from the exact silhouettes.

Usage: python3 scripts/check/segment_fit.py RIG SCENE_DIR… (each written by `handclay sim
--images …`, with truth.json). Prints, per scene, each fit's mean keypoint error against the
truth (exact silhouettes; adaptive and classic segmentation) and the adaptive fit's distance
from the exact one, in mm, then the states."""
import json, subprocess, sys
import os
H=os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "target", "release", "handclay")
def kp(args):
    out = subprocess.run([H,'fit','--json']+args, capture_output=True, text=True)
    if out.returncode: return None, out.stderr[-300:]
    d = json.loads(out.stdout); return d['keypoints'], d.get('trusted', d.get('state'))
def dist(a,b):
    ks=[k for k in a if k in b]
    return sum(sum((a[k][i]-b[k][i])**2 for i in range(3))**0.5 for k in ks)/len(ks)
rig=sys.argv[1]
for d in sys.argv[2:]:
    t=json.load(open(d+'/truth.json'))['keypoints']
    s,st1=kp(['--rig',rig,'--silhouettes',d])
    i,st2=kp(['--rig',rig,'--images',d+'/images','--background',d+'/background'])
    c,st3=kp(['--rig',rig,'--images',d+'/images','--background',d+'/background','--model','classic'])
    f=lambda x: 'failed' if x is None else '%.2f'%dist(x,t)
    print(d, 'exact→truth', f(s), 'adaptive→truth', f(i), 'classic→truth', f(c), 'adaptive↔exact', 'n/a' if (s is None or i is None) else '%.2f'%dist(s,i), st1, st2, st3)
