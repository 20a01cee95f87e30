// shellgrip_sensor.ino - stream an NXP MPXV5004DP (FRDMSTBCDP5004 shield) from an Arduino UNO.
//
// Line format (ASCII, one sample per line, '\n' only):
//     t_us,seq,adc_raw
//   t_us    micros() at the conversion (unsigned 32 bit, wraps after ~71.6 min)
//   seq     sample counter (unsigned 32 bit), +1 per sample: the host detects drops by gaps
//   adc_raw analogRead() of the sensor output, 0..1023 (10 bit, 5 V reference)
// A header line starting with '#' is printed at boot and on request.
//
// Single-character commands on the serial line:
//   's' start streaming (restarts the schedule; seq continues)
//   'x' stop streaming
//   'h' print the header
//   '1'..'5' sample rate 100..500 Hz (prints the header again)
//
// 115200 baud, 8N1.  At 500 Hz a line of up to ~22 bytes needs ~11 kB/s, close to the
// 11.5 kB/s the line carries: use 500 Hz only with short counters, 200 Hz by default.
// Wiring: shield output -> A0, shield and UNO on the same 5 V rail (ratiometric, so the
// supply cancels: P[kPa] = 5 * adc / 1024 - 1 for the P1 - P2 difference).

const unsigned long BAUD = 115200;
const int SENSOR_PIN = A0;
const char VERSION[] = "1";

unsigned long periodUs = 5000UL;  // 200 Hz
unsigned long nextUs = 0;
unsigned long seq = 0;
bool streaming = false;

void printHeader() {
  Serial.print(F("# shellgrip_sensor v"));
  Serial.print(VERSION);
  Serial.print(F(" format=t_us,seq,adc_raw rate_hz="));
  Serial.print(1000000UL / periodUs);
  Serial.print(F(" adc_bits=10 vref=5.0 sensor=MPXV5004DP pin=A0"));
  Serial.print('\n');
}

void setup() {
  Serial.begin(BAUD);
  analogReference(DEFAULT);  // AVCC = the 5 V rail that also feeds the sensor
  printHeader();
}

void handleCommands() {
  while (Serial.available() > 0) {
    char c = (char)Serial.read();
    if (c == 's') {
      streaming = true;
      nextUs = micros();
    } else if (c == 'x') {
      streaming = false;
    } else if (c == 'h') {
      printHeader();
    } else if (c >= '1' && c <= '5') {
      periodUs = 1000000UL / (100UL * (unsigned long)(c - '0'));
      printHeader();
    }
  }
}

void loop() {
  handleCommands();
  if (!streaming) {
    return;
  }
  unsigned long now = micros();
  if ((long)(now - nextUs) < 0) {
    return;
  }
  int adc = analogRead(SENSOR_PIN);
  Serial.print(now);
  Serial.print(',');
  Serial.print(seq);
  Serial.print(',');
  Serial.print(adc);
  Serial.print('\n');
  seq++;
  nextUs += periodUs;
  // if printing fell behind (host not reading), restart the schedule instead of bursting
  if ((long)(micros() - nextUs) > (long)(4 * periodUs)) {
    nextUs = micros() + periodUs;
  }
}
