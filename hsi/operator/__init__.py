"""The operator: whoever shows gestures to the swarm (a scripted plan or a live camera)."""
