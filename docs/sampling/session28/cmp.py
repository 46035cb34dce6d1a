import json, os
from acpl.evaluate import sign_test
def load(kind, s):
    if kind == "jit": return json.load(open(f"../../generalisation/session27/cells/default/rotate-grasp-teapot/s{s}-ood.json"))
    if kind == "onnx": return json.load(open(f"onnx-s{s}-ood.json"))
    return json.load(open(f"{kind}-s{s}-ood.json"))
for a, b in (("eager", "jit"), ("onnx", "jit"), ("onnx", "eager")):
    oa = ob = both = nei = 0; na = nb = 0
    for s in range(3):
        if not os.path.isfile(f"eager-s{s}-ood.json"): continue
        A, B = load(a, s), load(b, s)
        for x, y in zip(A["per_episode"], B["per_episode"]):
            na += x["success"]; nb += y["success"]
            if x["success"] and y["success"]: both += 1
            elif x["success"]: oa += 1
            elif y["success"]: ob += 1
            else: nei += 1
    print(f"{a} vs {b}: {a} {na}, {b} {nb}; both {both}, only {a} {oa}, only {b} {ob}, neither {nei}, p {sign_test(oa, ob):.2f}")
