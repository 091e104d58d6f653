"""Random structures (hpsweep.structure) for the tests of the builder and the kernel: any topology, not only the
vehicles written."""

import numpy as np

from hpsweep.structure import Element, Output, Structure


def random_structure(rng, n=6, n_elements=9, n_inputs=2, width=3, stiffness=(1.0, 10.0), damping=(0.2, 2.0),
                     hold=(0.5, 2.0)):
    """A random symmetric positive-definite mass matrix (full: every coordinate coupled), random sparse rows of
    ``width`` coordinates, linear springs (``stiffness`` range) and dampers (``damping`` range), the first
    ``n_inputs`` measured from a road input each (undamped); every coordinate also held by a spring and damper
    ``hold``, so the system is asymptotically stable whatever the rows."""
    a = rng.normal(size=(n, n))
    mass = a @ a.T + n * np.eye(n)
    mass = 0.5 * (mass + mass.T)
    elements = []
    for e in range(n_elements):
        cols = rng.choice(n, size=width, replace=False)
        road = e < n_inputs
        elements.append(Element("spring", tuple((int(i), float(rng.normal())) for i in cols),
                                float(rng.uniform(*stiffness)), 0.0 if road else float(rng.uniform(*damping)),
                                input=e if road else -1, label=f"e{e}"))
    elements += [Element("spring", ((i, 1.0),), hold[0], hold[1], label=f"hold{i}") for i in range(n)]
    outputs = {"q0": Output("q", ((0, 1.0), (1, -0.5))), "q1": Output("q", ((1, 1.0),)), "v1": Output("v", ((1, 1.0),)),
               "v2": Output("v", ((2, 2.0),)), "a2": Output("a", ((2, 1.0), (n - 1, 0.3))),
               "d0": Output("q", elements[0].row, input=0)}
    return Structure(tuple(f"c{i}" for i in range(n)), mass, tuple(elements), n_inputs=n_inputs, outputs=outputs)
