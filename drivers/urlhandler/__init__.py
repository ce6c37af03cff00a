"""pyserial URL handlers of this project (``serial.protocol_handler_packages``; registered
by :func:`drivers.serial_link.open_serial`): ``tcplisten://HOST:PORT``."""
