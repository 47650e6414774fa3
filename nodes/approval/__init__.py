"""Approval: the gates that say whether the executor may carry out a plan (``gate``: auto or operator; the operator
one is ``operator_gate``) and the operator node's proposal desk, which decides whether to ask (``proposal_desk``)."""
