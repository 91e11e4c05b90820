"""Wire protocols of the cell: EGM, RDT, RWS client and server, netftapi2.xml, UDP helpers,
sequence tracking, the ingest and supervision cores."""
