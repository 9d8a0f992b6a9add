"""The paper's reproduction, built only on the public library: ``pidac reproduce``
(:mod:`pidac.paper.report`), the studies behind it (:mod:`pidac.paper.studies`), the fault table
(:mod:`pidac.paper.fault_table`), the soak run (:mod:`pidac.paper.soak`) and the HTML report
(:mod:`pidac.paper.html`).
"""
