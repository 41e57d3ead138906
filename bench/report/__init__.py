"""The results site of ``groundmap report``: static pages made from run folders (:mod:`.site`)."""
