"""Network rehearsal lab: impaired links between network namespaces (tests, benches, lab rehearsals)."""
