"""`tether conformance`: the learner's side of a scripted session, for a simulator author to check
a simulator against every rule of docs/protocol.md (docs/conformance.md).

``script`` is what the session asks of the simulator, ``session`` plays it over a socket,
``report`` keeps each check's verdict and prints it, ``command`` ties them to the command line.
"""
