"""The toy model (toy.yaml) per sample with the standard library alone, to run in a bare
virtual environment (requirements.txt)."""


def one(inputs: dict) -> dict:
    a, b, c = inputs["a"], inputs["b"], inputs["c"]
    return {"y": a + b * c, "z": a * b, "s": [a, b, c]}
