"""The wire format: topics, joint order, CDR bytes read and written."""
