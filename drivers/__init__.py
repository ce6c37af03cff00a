"""drivers: instruments and links - sans-IO codecs, device emulators, transports, host drivers."""
