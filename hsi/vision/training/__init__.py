"""Training-only code: the block split, augmentations, training, adaptation, metrics, benches.

Nothing at run time (pipeline, model, classifier, filter, eyes, frame sources) imports this
package, and a robot agent never reaches it: `hsi train`, `hsi eval`, `hsi adapt` and the benches
do. Modules: `data` (block split, loading), `augment`, `train`, `metrics`, `evaluate`, `bench`
(the filter's transition bench).
"""
