<?xml version="1.0" encoding="utf-8"?>
<scenario timeStepSize="0.1"><lanelet id="1"/></scenario>
