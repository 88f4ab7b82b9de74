"""Feature induction (level 1 of TwoLIP): proposers and the collision-guided repair loop."""
