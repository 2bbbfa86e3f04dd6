"""Files and the terminal, for every stage: what knows bytes, not scenes.

* :mod:`.atomic`: atomic file writes (a reader never sees a half-written file);
* :mod:`.images`: the one image reader and writer (PNG 8/16-bit through pypng, ``.npy``);
* :mod:`.progress`: one-line progress displays on stderr.

Nothing here imports another stage of jaxshade; the scene's own documents are
:mod:`jaxshade.scene.document`.
"""
