//! (to be written: sonar characterisation tables, thesis Tables 4.1/4.2)
